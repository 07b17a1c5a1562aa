"""SAC on the vectorized simulator, on the shared harness (same interface as PPO).

Each update steps every world ``sac.num_steps`` times (uniform random actions during
the warm-up), writes the transitions into the on-device replay buffer and then takes
``sac.gradient_steps`` gradient steps on uniformly sampled minibatches. Transitions
store the true next observation (``final_obs`` on autoreset) and the ``terminated``
flag, so timeouts bootstrap and collisions do not. Agents are a batch axis: one
parameter-shared actor and critic pair; transitions of finished agents are masked.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxnav.algorithms.base import BaseLearner, step_stats
from jaxnav.algorithms.sac.buffer import ReplayBuffer
from jaxnav.algorithms.sac.losses import (
    alpha_loss,
    clamp_log_std,
    critic_target,
    piecewise_alpha,
    squashed_sample,
)
from jaxnav.config import Config
from jaxnav.networks import QCritic, RunningStats, TanhGaussianActor, encoder_kwargs
from jaxnav.networks.distributions import deterministic_action


class Transition(NamedTuple):
    """One step of M = W * N agents, flattened (M, ...); the n-step window stacks the
    last ``n_step`` of them to (n_step, M, ...)."""

    obs: jax.Array  # (M, D) raw observation acted on
    action: jax.Array  # (M, 2) action in [-1, 1]
    reward: jax.Array  # (M,)
    term: jax.Array  # (M,) bool: terminated (no bootstrap)
    boundary: jax.Array  # (M,) bool: terminated or truncated (n-step returns stop here)
    next_obs: jax.Array  # (M, D) true next raw observation (final_obs on autoreset)
    active: jax.Array  # (M,) bool: the agent was still in its episode


class NStepTransition(NamedTuple):
    """What the replay buffer stores: an n-step transition, (M, ...) when written and
    (capacity, ...) / (batch, ...) in the buffer and its samples."""

    obs: jax.Array  # (M, D) raw observation at the window's start
    action: jax.Array  # (M, 2) action taken there
    reward: jax.Array  # (M,) discounted reward sum up to the first boundary (or n steps)
    term: jax.Array  # (M,) bool: the last step used terminated
    boundary: jax.Array  # (M,) bool: the last step used ended its episode
    next_obs: jax.Array  # (M, D) raw observation after the last step used
    active: jax.Array  # (M,) bool: a real transition (loss mask)
    discount: jax.Array  # (M,) gamma ** (steps used): the bootstrap's discount


@struct.dataclass
class SACState:
    params: dict  # {"actor", "q1", "q2", "log_alpha"}
    target: dict  # {"q1", "q2"} Polyak-averaged copies
    opt_state: dict  # per part
    obs_stats: RunningStats
    buffer: ReplayBuffer | None  # of NStepTransition
    window: Transition  # (n_step, M, ...) the last n_step transitions (n-step returns)
    env_state: Any
    obs: jax.Array  # (W, N, D)
    key: jax.Array
    update: jax.Array  # () int32
    env_steps: jax.Array  # () int32 world steps so far


class SAC(BaseLearner):
    """See the module docstring. ``cfg`` is the whole run's Config."""

    policy_kind = "tanh_gaussian"

    def __init__(self, cfg: Config, env, env_params):
        s = cfg.sac
        super().__init__(cfg, env, env_params, s.num_steps, s.normalize_obs)
        self.s = s
        self.target_entropy = -2.0 if s.target_entropy is None else s.target_entropy
        enc = encoder_kwargs(cfg.network, env.layout)
        self.actor = TanhGaussianActor(2, enc)
        self.critic = QCritic(enc)
        self.tx = {k: optax.adam(s.learning_rate) for k in ("actor", "critic", "alpha")}

    # -- policy ---------------------------------------------------------------------
    def act(self, actor_params, obs_stats: RunningStats, obs: jax.Array) -> jax.Array:
        """Deterministic action tanh(mean) for raw observations (..., D)."""
        out = self.actor.apply(actor_params, self.normalize(obs_stats, obs))
        return deterministic_action(self.policy_kind, out)

    def _policy(self, actor_params, obs_n, key):
        mean, raw = self.actor.apply(actor_params, obs_n)
        return squashed_sample(key, mean, clamp_log_std(raw))

    def alpha(self, params: dict, env_steps: jax.Array) -> jax.Array:
        if self.s.alpha == "auto":
            return jnp.exp(params["log_alpha"])
        if self.s.alpha == "fixed":
            return jnp.asarray(self.s.init_alpha, jnp.float32)
        return piecewise_alpha(env_steps, self.s.alpha_boundaries, self.s.alpha_values)

    # -- state ----------------------------------------------------------------------
    def init(self, key: jax.Array) -> SACState:
        k_a, k_1, k_2, k_env, key = jax.random.split(key, 5)
        obs, env_state = self.reset_worlds(k_env)
        d = obs[0]
        a = jnp.zeros((self.num_agents, 2))
        params = {
            "actor": self.actor.init(k_a, d),
            "q1": self.critic.init(k_1, d, a),
            "q2": self.critic.init(k_2, d, a),
            "log_alpha": jnp.asarray(math.log(self.s.init_alpha), jnp.float32),
        }
        opt = {
            "actor": self.tx["actor"].init(params["actor"]),
            "critic": self.tx["critic"].init({"q1": params["q1"], "q2": params["q2"]}),
            "alpha": self.tx["alpha"].init(params["log_alpha"]),
        }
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
        window = jax.tree_util.tree_map(
            lambda x: jnp.zeros((self.s.n_step, m, *x.shape), x.dtype), one
        )
        return SACState(
            params=params,
            target={"q1": params["q1"], "q2": params["q2"]},
            opt_state=opt,
            obs_stats=RunningStats.create((obs.shape[-1],)),
            buffer=ReplayBuffer.create(self.s.buffer_size, example),
            window=window,
            env_state=env_state,
            obs=obs,
            key=key,
            update=jnp.zeros((), jnp.int32),
            env_steps=jnp.zeros((), jnp.int32),
        )

    def buffer_bytes(self, state: SACState) -> int:
        return sum(x.size * x.dtype.itemsize for x in jax.tree_util.tree_leaves(state.buffer))

    def describe(self, state: SACState) -> str:
        """The replay buffer's size (``state``: all seeds, as the host loop holds it)."""
        stored = "included in" if self.s.checkpoint_buffer else "left out of"
        return (
            f"replay buffer: {self.s.buffer_size:,} transitions per seed, "
            f"{self.buffer_bytes(state) / 2**20:,.0f} MiB ({stored} checkpoints)"
        )

    def checkpoint_state(self, state: SACState) -> SACState:
        """What a checkpoint stores: the buffer only with ``sac.checkpoint_buffer``."""
        return state if self.s.checkpoint_buffer else state.replace(buffer=None)

    def from_checkpoint(self, template: SACState, saved: SACState) -> SACState:
        """A resumable state from a stored one (an empty buffer if it was not stored)."""
        return saved if self.s.checkpoint_buffer else saved.replace(buffer=template.buffer)

    # -- n-step ---------------------------------------------------------------------
    def _nstep(self, window: Transition) -> NStepTransition:
        """The n-step transition starting at the oldest entry of the window (M agents)."""
        n, g = self.s.n_step, self.s.gamma
        alive = jnp.ones_like(window.reward[0])
        ret = jnp.zeros_like(alive)
        end = jnp.zeros_like(alive, dtype=jnp.int32) + (n - 1)
        found = jnp.zeros_like(alive, dtype=bool)
        for k in range(n):
            ret = ret + alive * (g**k) * window.reward[k]
            stop = window.boundary[k] & ~found
            end = jnp.where(stop, k, end)
            found = found | stop
            alive = alive * (1.0 - window.boundary[k].astype(jnp.float32))
        pick = lambda x: jnp.take_along_axis(x, end.reshape(1, -1, *([1] * (x.ndim - 2))), axis=0)[
            0
        ]
        return NStepTransition(
            obs=window.obs[0],
            action=window.action[0],
            reward=ret,
            term=pick(window.term),
            boundary=pick(window.boundary),
            next_obs=pick(window.next_obs),
            active=window.active[0],
            discount=g ** (end.astype(jnp.float32) + 1.0),
        )

    # -- one update -----------------------------------------------------------------
    def _collect(self, state: SACState):
        s, w, m = self.s, self.num_worlds, self.num_worlds * self.num_agents

        def step(st: SACState, _):
            key, k_act, k_rand, k_env = jax.random.split(st.key, 4)
            obs_n = self.normalize(st.obs_stats, st.obs)
            action, _ = self._policy(st.params["actor"], obs_n, k_act)
            random = jax.random.uniform(k_rand, action.shape, minval=-1.0, maxval=1.0)
            action = jnp.where(st.env_steps < s.warmup_steps, random, action)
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
            window = jax.tree_util.tree_map(
                lambda win, x: jnp.concatenate([win[1:], x[None]]), st.window, tr
            )
            out = self._nstep(window)
            # the window is full only after n_step - 1 steps of the whole run
            out = out._replace(active=out.active & (st.env_steps >= (s.n_step - 1) * w))
            stats = step_stats(info, reward)
            st = st.replace(
                env_state=env_state,
                obs=obs,
                key=key,
                window=window,
                buffer=st.buffer.add(out),
                env_steps=st.env_steps + w,
                obs_stats=st.obs_stats.update(tr.obs, tr.active),
            )
            return st, stats

        state, stats = jax.lax.scan(step, state, None, length=s.num_steps)
        return state, jax.tree_util.tree_map(jnp.sum, stats)

    def _gradient_step(self, state: SACState, key: jax.Array):
        s = self.s
        k_batch, k_next, k_new = jax.random.split(key, 3)
        b = state.buffer.sample(k_batch, s.batch_size)
        obs_n = self.normalize(state.obs_stats, b.obs)
        next_n = self.normalize(state.obs_stats, b.next_obs)
        mask = b.active.astype(jnp.float32)
        count = jnp.maximum(jnp.sum(mask), 1.0)
        params = state.params
        alpha = self.alpha(params, state.env_steps)

        next_a, next_logp = self._policy(params["actor"], next_n, k_next)
        y = critic_target(
            b.reward,
            b.discount,
            b.term,
            self.critic.apply(state.target["q1"], next_n, next_a),
            self.critic.apply(state.target["q2"], next_n, next_a),
            next_logp,
            alpha,
        )
        y = jax.lax.stop_gradient(y)

        def critic_loss(qp):
            q1 = self.critic.apply(qp["q1"], obs_n, b.action)
            q2 = self.critic.apply(qp["q2"], obs_n, b.action)
            return 0.5 * jnp.sum(mask * ((q1 - y) ** 2 + (q2 - y) ** 2)) / count, q1

        qp = {"q1": params["q1"], "q2": params["q2"]}
        (c_loss, q1), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(qp)
        c_upd, c_opt = self.tx["critic"].update(c_grads, state.opt_state["critic"], qp)
        qp = optax.apply_updates(qp, c_upd)

        def actor_loss(ap):
            a, logp = self._policy(ap, obs_n, k_new)
            q = jnp.minimum(
                self.critic.apply(qp["q1"], obs_n, a), self.critic.apply(qp["q2"], obs_n, a)
            )
            return jnp.sum(mask * (alpha * logp - q)) / count, logp

        (a_loss, logp), a_grads = jax.value_and_grad(actor_loss, has_aux=True)(params["actor"])
        a_upd, a_opt = self.tx["actor"].update(a_grads, state.opt_state["actor"], params["actor"])
        actor = optax.apply_updates(params["actor"], a_upd)

        log_alpha, al_opt = params["log_alpha"], state.opt_state["alpha"]
        al_loss = jnp.zeros(())
        if s.alpha == "auto":
            al_loss, al_grad = jax.value_and_grad(alpha_loss)(
                log_alpha, logp, self.target_entropy, b.active
            )
            al_upd, al_opt = self.tx["alpha"].update(al_grad, al_opt, log_alpha)
            log_alpha = optax.apply_updates(log_alpha, al_upd)

        target = jax.tree_util.tree_map(lambda t, p: (1 - s.tau) * t + s.tau * p, state.target, qp)
        learned = {
            "params": {"actor": actor, "q1": qp["q1"], "q2": qp["q2"], "log_alpha": log_alpha},
            "target": target,
            "opt_state": {"actor": a_opt, "critic": c_opt, "alpha": al_opt},
        }
        info = {
            "critic_loss": c_loss,
            "actor_loss": a_loss,
            "alpha_loss": al_loss,
            "alpha": alpha,
            "q_mean": jnp.sum(mask * q1) / count,
            "entropy": -jnp.sum(mask * logp) / count,
        }
        return learned, info

    def update(self, state: SACState) -> tuple[SACState, dict]:
        state, stats = self._collect(state)
        learning = (state.env_steps >= self.s.warmup_steps) & (
            state.buffer.size >= self.s.batch_size
        )
        key, k_grad = jax.random.split(state.key)

        def grad(st, k):
            learned, info = self._gradient_step(st, k)
            # before learning starts keep the old networks (only they are selected: the
            # buffer is never copied) and report zeros
            old = {"params": st.params, "target": st.target, "opt_state": st.opt_state}
            keep = jax.tree_util.tree_map(lambda a, b: jnp.where(learning, a, b), learned, old)
            return st.replace(**keep), jax.tree_util.tree_map(
                lambda x: jnp.where(learning, x, 0.0), info
            )

        state, infos = jax.lax.scan(
            grad, state.replace(key=key), jax.random.split(k_grad, self.s.gradient_steps)
        )
        metrics = jax.tree_util.tree_map(jnp.mean, infos)
        metrics["loss"] = metrics["critic_loss"] + metrics["actor_loss"]
        metrics["learning"] = learning.astype(jnp.float32)
        metrics["buffer_size"] = state.buffer.size.astype(jnp.float32)
        metrics.update(stats)
        return state.replace(update=state.update + 1), metrics
