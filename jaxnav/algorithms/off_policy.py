"""The loop every off-policy learner shares (SAC, DQN, TD3, DDPG), written once.

Each update steps every world ``num_steps`` times with the learner's exploration policy
(uniform random actions during the warm-up), folds the last ``n_step`` one-step records
into n-step transitions (:mod:`jaxnav.algorithms.replay`) and writes them into the
on-device replay buffer, then takes ``gradient_steps`` gradient steps on sampled
minibatches (prioritized ones update their priorities from the learner's TD errors).
Agents are a batch axis: one parameter-shared set of networks; transitions of finished
agents are masked.

A learner subclasses :class:`OffPolicyLearner` and writes only its networks and loss:

* ``init_learner(keys, obs, action) -> (params, target, opt_state)`` (three PRNG keys)
  for one world's
  (N, D) observations and (N, ...) zero actions; ``params["actor"]`` is what
  ``act`` and export read (override ``policy_params`` otherwise);
* ``explore(state, obs_n, key) -> (action, noise)``: the behaviour policy on
  normalized (W, N, D) observations; ``noise`` is the learner's exploration state
  (``init_noise()``, None by default; per-agent leaves (W, N, ...) are zeroed where an
  agent's episode ends);
* ``learn(state, batch, weights, keys, step) -> (learned, info, td_error)``: one
  gradient step on a sampled :class:`~jaxnav.algorithms.replay.NStepTransition` batch
  with importance ``weights``; ``info`` includes ``loss``; ``learned`` holds new
  ``params``, ``target`` and ``opt_state``; ``td_error`` (B,) sets the priorities;
  ``step`` is the index of the gradient step in the run (for delayed or periodic
  updates); ``keys`` two PRNG keys;
* ``random_action(key, shape)`` (continuous uniform in [-1, 1] by default) and
  ``action_example()`` (one agent's zero action).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxnav.algorithms.base import BaseLearner, step_stats
from jaxnav.algorithms.replay import (
    NStepTransition,
    ReplayBuffer,
    Transition,
    empty_window,
    nstep,
    per_beta,
    push,
)
from jaxnav.networks import RunningStats


@struct.dataclass
class OffPolicyState:
    params: dict  # the learned networks ({"actor", ...})
    target: dict  # their target copies
    opt_state: dict  # per part
    obs_stats: RunningStats
    buffer: ReplayBuffer | None  # of NStepTransition
    window: Transition  # (n_step, M, ...) the last n_step transitions (n-step returns)
    env_state: Any
    obs: jax.Array  # (W, N, D)
    key: jax.Array
    update: jax.Array  # () int32
    env_steps: jax.Array  # () int32 world steps so far
    noise: Any = None  # the exploration state (e.g. Ornstein-Uhlenbeck), None if stateless


class OffPolicyLearner(BaseLearner):
    """See the module docstring. ``section`` is the learner's config section (an
    :class:`~jaxnav.config.OffPolicyConfig`)."""

    def __init__(self, cfg, env, env_params, section):
        super().__init__(cfg, env, env_params, section.num_steps, section.normalize_obs)
        self.o = section
        self.num_actions = env.num_actions  # None: continuous (2,) actions

    def learning_rate(self, lr: float, every: int = 1):
        """``lr``, or with ``anneal_lr`` a schedule falling linearly to 0 over the run's
        learning updates of an optimizer that steps every ``every``-th gradient step (the
        optimizers count only the gradient steps after the warm-up)."""
        if not self.o.anneal_lr:
            return lr
        learning = self.num_updates - self.o.warmup_steps // self.steps_per_update
        return optax.linear_schedule(lr, 0.0, max(learning * self.o.gradient_steps // every, 1))

    # -- hooks (see the module docstring) ---------------------------------------------
    def action_example(self) -> jax.Array:
        if self.num_actions is None:
            return jnp.zeros((2,))
        return jnp.zeros((), jnp.int32)

    def random_action(self, key: jax.Array, shape: tuple[int, ...]) -> jax.Array:
        if self.num_actions is None:
            return jax.random.uniform(key, shape, minval=-1.0, maxval=1.0)
        return jax.random.randint(key, shape, 0, self.num_actions)

    def init_noise(self) -> Any:
        return None

    def init_learner(self, key, obs, action):
        raise NotImplementedError

    def explore(self, state: OffPolicyState, obs_n: jax.Array, key: jax.Array):
        raise NotImplementedError

    def learn(self, state: OffPolicyState, batch: NStepTransition, weights, keys, step):
        raise NotImplementedError

    # -- state ------------------------------------------------------------------------
    def init(self, key: jax.Array) -> OffPolicyState:
        *k_net, k_env, key = jax.random.split(key, 5)
        obs, env_state = self.reset_worlds(k_env)
        d = obs[0]
        a = jnp.broadcast_to(self.action_example(), (self.num_agents, *self.action_example().shape))
        params, target, opt_state = self.init_learner(k_net, d, a)
        m = self.num_worlds * self.num_agents
        one = Transition(
            obs=d[0],
            action=a[0],
            reward=jnp.zeros(()),
            term=jnp.zeros((), bool),
            boundary=jnp.zeros((), bool),
            next_obs=d[0],
            active=jnp.zeros((), bool),
        )
        example = NStepTransition(*one, discount=jnp.zeros(()))
        return OffPolicyState(
            params=params,
            target=target,
            opt_state=opt_state,
            obs_stats=RunningStats.create((obs.shape[-1],)),
            buffer=ReplayBuffer.create(self.o.buffer_size, example, self.o.prioritized),
            window=empty_window(one, self.o.n_step, m),
            env_state=env_state,
            obs=obs,
            key=key,
            update=jnp.zeros((), jnp.int32),
            env_steps=jnp.zeros((), jnp.int32),
            noise=self.init_noise(),
        )

    def buffer_bytes(self, state: OffPolicyState) -> int:
        return sum(x.size * x.dtype.itemsize for x in jax.tree_util.tree_leaves(state.buffer))

    def describe(self, state: OffPolicyState) -> str:
        """The replay buffer's size (``state``: all seeds, as the host loop holds it)."""
        stored = "included in" if self.o.checkpoint_buffer else "left out of"
        return (
            f"replay buffer: {self.o.buffer_size:,} transitions per seed, "
            f"{self.buffer_bytes(state) / 2**20:,.0f} MiB ({stored} checkpoints)"
        )

    def checkpoint_state(self, state: OffPolicyState) -> OffPolicyState:
        """What a checkpoint stores: the buffer only with ``checkpoint_buffer``."""
        return state if self.o.checkpoint_buffer else state.replace(buffer=None)

    def from_checkpoint(self, template: OffPolicyState, saved: OffPolicyState) -> OffPolicyState:
        """A resumable state from a stored one (an empty buffer if it was not stored)."""
        return saved if self.o.checkpoint_buffer else saved.replace(buffer=template.buffer)

    # -- one update ---------------------------------------------------------------------
    def _collect(self, state: OffPolicyState):
        o, w, m = self.o, self.num_worlds, self.num_worlds * self.num_agents

        def step(st: OffPolicyState, _):
            key, k_act, k_rand, k_env = jax.random.split(st.key, 4)
            obs_n = self.normalize(st.obs_stats, st.obs)
            action, noise = self.explore(st, obs_n, k_act)
            random = self.random_action(k_rand, action.shape)
            action = jnp.where(st.env_steps < o.warmup_steps, random, action)
            obs, env_state, reward, term, trunc, info = self.step_worlds(
                k_env, st.env_state, action
            )
            flat = lambda x: x.reshape(m, *x.shape[2:])
            tr = Transition(
                obs=flat(st.obs),
                action=flat(action),
                reward=flat(reward),
                term=flat(term),
                boundary=flat(term | trunc),
                next_obs=flat(info["final_obs"]),
                active=flat(info["active"]),
            )
            window = push(st.window, tr)
            out = nstep(window, o.gamma)
            # the window is full only after n_step - 1 steps of the whole run
            out = out._replace(active=out.active & (st.env_steps >= (o.n_step - 1) * w))
            done = term | trunc  # (W, N)
            noise = jax.tree_util.tree_map(
                lambda x: jnp.where(done.reshape(*done.shape, *([1] * (x.ndim - 2))), 0.0, x),
                noise,
            )
            stats = step_stats(info, reward)
            st = st.replace(
                env_state=env_state,
                obs=obs,
                key=key,
                window=window,
                buffer=st.buffer.add(out, valid=out.active),
                env_steps=st.env_steps + w,
                obs_stats=st.obs_stats.update(tr.obs, tr.active),
                noise=noise,
            )
            return st, stats

        state, stats = jax.lax.scan(step, state, None, length=o.num_steps)
        return state, jax.tree_util.tree_map(jnp.sum, stats)

    def _gradient_step(self, state: OffPolicyState, key: jax.Array, step: jax.Array):
        k_batch, k1, k2 = jax.random.split(key, 3)
        beta = per_beta(self.o.priority_beta, state.env_steps, self.cfg.train.total_steps)
        batch, idx, weights = state.buffer.sample(k_batch, self.o.batch_size, beta)
        learned, info, td = self.learn(state, batch, weights, (k1, k2), step)
        return learned, info, idx, td, batch.active

    def update(self, state: OffPolicyState) -> tuple[OffPolicyState, dict]:
        o = self.o
        state, stats = self._collect(state)
        learning = (state.env_steps >= o.warmup_steps) & (state.buffer.size >= o.batch_size)
        key, k_grad = jax.random.split(state.key)

        def grad(st, x):
            k, i = x
            step = st.update * o.gradient_steps + i
            learned, info, idx, td, active = self._gradient_step(st, k, step)
            # before learning starts keep the old networks (only they are selected: the
            # buffer is never copied) and report zeros
            old = {"params": st.params, "target": st.target, "opt_state": st.opt_state}
            keep = jax.tree_util.tree_map(lambda a, b: jnp.where(learning, a, b), learned, old)
            st = st.replace(**keep)
            if st.buffer.prioritized:
                old_p = st.buffer.priority[idx]
                new_p = (jnp.abs(td) + o.priority_eps) ** o.priority_alpha
                new_p = jnp.where(active, new_p, 0.0)  # masked slots are never drawn
                buf = st.buffer.replace(
                    priority=st.buffer.priority.at[idx].set(jnp.where(learning, new_p, old_p)),
                    max_priority=jnp.where(
                        learning,
                        jnp.maximum(st.buffer.max_priority, jnp.max(new_p)),
                        st.buffer.max_priority,
                    ),
                )
                st = st.replace(buffer=buf)
            return st, jax.tree_util.tree_map(lambda x: jnp.where(learning, x, 0.0), info)

        steps = jnp.arange(o.gradient_steps, dtype=jnp.int32)
        state, infos = jax.lax.scan(
            grad, state.replace(key=key), (jax.random.split(k_grad, o.gradient_steps), steps)
        )
        metrics = jax.tree_util.tree_map(jnp.mean, infos)
        metrics["learning"] = learning.astype(jnp.float32)
        metrics["buffer_size"] = state.buffer.size.astype(jnp.float32)
        metrics.update(stats)
        return state.replace(update=state.update + 1), metrics


def polyak(target, online, tau: float):
    """(1 - tau) * target + tau * online, leaf by leaf (tau = 1: a copy)."""
    return jax.tree_util.tree_map(lambda t, p: (1 - tau) * t + tau * p, target, online)


def masked_mean(x: jax.Array, mask: jax.Array) -> jax.Array:
    m = mask.astype(jnp.float32)
    return jnp.sum(m * x) / jnp.maximum(jnp.sum(m), 1.0)


def linear_or_exponential(kind: str, start: float, end: float, steps: int, t: jax.Array):
    """A schedule from ``start`` (t = 0) to ``end`` (t >= steps): linear interpolation,
    or geometric (exponential) decay reaching ``end`` at ``steps``."""
    frac = jnp.clip(t.astype(jnp.float32) / steps, 0.0, 1.0)
    if kind == "linear":
        return start + (end - start) * frac
    return start * (end / start) ** frac if start > 0 else jnp.zeros(())
