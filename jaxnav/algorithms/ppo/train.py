"""PPO on the vectorized simulator: rollout + update entirely inside ``jit``.

``PPO(cfg, env, env_params)`` gives ``init(key)``, ``update(state)``, ``chunk(state)``
(a ``lax.scan`` of ``train.updates_per_chunk`` updates, what the host loop calls) and
``train(key)`` (the whole run as one jittable function: ``jax.vmap(ppo.train)(keys)``
trains several seeds at once). Agents are a batch axis: one parameter-shared policy,
each agent acting on its own observation; transitions of agents that had already
finished are masked out of every loss.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxnav.algorithms.base import BaseLearner, step_stats
from jaxnav.algorithms.ppo.losses import gae, masked_mean, ppo_losses
from jaxnav.config import Config
from jaxnav.networks import CategoricalActor, Critic, GaussianActor, RunningStats, encoder_kwargs
from jaxnav.networks.distributions import (
    categorical_entropy,
    categorical_log_prob,
    deterministic_action,
    gaussian_entropy,
    gaussian_log_prob,
    unit_disc,
)


@struct.dataclass
class PPOState:
    params: dict  # {"actor": ..., "critic": ...}
    opt_state: Any
    obs_stats: RunningStats  # (D,) observation normalizer
    ret_stats: RunningStats  # () running std of the discounted return (reward scaling)
    ret_acc: jax.Array  # (W, N) discounted return so far
    env_state: Any
    obs: jax.Array  # (W, N, D) raw observations
    key: jax.Array
    update: jax.Array  # () int32 updates done


class Transition(NamedTuple):
    """One rollout step of W worlds x N agents; the rollout's ``lax.scan`` stacks T
    steps to (T, W, N, ...)."""

    obs: jax.Array  # (W, N, D) raw observation acted on
    obs_n: jax.Array  # (W, N, D) the same, normalized with the rollout's statistics
    action: jax.Array  # (W, N, 2) unclipped Gaussian sample, or (W, N) int discrete
    logp: jax.Array  # (W, N) log-probability of the action
    value: jax.Array  # (W, N) critic value of obs
    reward: jax.Array  # (W, N) training reward (divided by the return std if scaled)
    term: jax.Array  # (W, N) bool: the episode terminated (no bootstrap)
    boundary: jax.Array  # (W, N) bool: terminated or truncated (GAE stops here)
    active: jax.Array  # (W, N) bool: the agent was still in its episode (loss mask)
    final_obs: jax.Array  # (W, N, D) true next observation, before any autoreset


class Batch(NamedTuple):
    """What the PPO epochs train on: B = T * W * N samples with leading axis (B, ...),
    or one minibatch of them (B / num_minibatches, ...)."""

    obs_n: jax.Array  # (B, D) normalized observation
    action: jax.Array  # (B, 2) or (B,)
    logp: jax.Array  # (B,) log-probability under the rollout policy
    value: jax.Array  # (B,) value under the rollout critic
    active: jax.Array  # (B,) bool loss mask
    adv: jax.Array  # (B,) GAE advantage
    target: jax.Array  # (B,) value target (advantage + value)


class PPO(BaseLearner):
    """See the module docstring. ``cfg`` is the whole run's Config."""

    def __init__(self, cfg: Config, env, env_params):
        p = cfg.ppo
        super().__init__(cfg, env, env_params, p.num_steps, p.normalize_obs)
        self.p = p
        self.batch_size = p.num_steps * self.num_worlds * self.num_agents
        self.discrete = env.num_actions is not None
        enc = encoder_kwargs(cfg.network, env.layout)
        if self.discrete:
            self.actor = CategoricalActor(env.num_actions, enc)
        else:
            self.actor = GaussianActor(2, enc, p.init_log_std)
        self.critic = Critic(enc)
        lr = p.learning_rate
        if p.anneal_lr:
            lr = optax.linear_schedule(
                p.learning_rate, 0.0, self.num_updates * p.num_epochs * p.num_minibatches
            )
        self.tx = optax.chain(optax.clip_by_global_norm(p.max_grad_norm), optax.adam(lr, eps=1e-5))

    # -- policy -------------------------------------------------------------------
    @property
    def policy_kind(self) -> str:
        if self.discrete:
            return "categorical"
        return "gaussian_disc" if self.p.action_bound == "disc" else "gaussian"

    def act(self, actor_params, obs_stats: RunningStats, obs: jax.Array) -> jax.Array:
        """Deterministic action for raw observations (..., D): the mean (clipped to
        [-1, 1], or scaled into the unit disc with ``action_bound=disc``) or the most
        likely discrete action."""
        out = self.actor.apply(actor_params, self.normalize(obs_stats, obs))
        return deterministic_action(self.policy_kind, out)

    def _dist(self, actor_params, obs_n):
        return self.actor.apply(actor_params, obs_n)

    def _log_prob_entropy(self, out, action):
        if self.discrete:
            return categorical_log_prob(action, out), categorical_entropy(out)
        mean, log_std = out
        ent = jnp.broadcast_to(gaussian_entropy(log_std), mean.shape[:-1])
        return gaussian_log_prob(action, mean, log_std), ent

    def _env_action(self, action: jax.Array) -> jax.Array:
        """The command a sample makes (the log-probability stays the raw sample's)."""
        if self.discrete:
            return action
        if self.p.action_bound == "disc":
            return unit_disc(action)
        return jnp.clip(action, -1.0, 1.0)

    def _sample(self, out, key):
        if self.discrete:
            return jax.random.categorical(key, out)
        mean, log_std = out
        return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)

    # -- state --------------------------------------------------------------------
    def init(self, key: jax.Array) -> PPOState:
        k_a, k_c, k_env, key = jax.random.split(key, 4)
        obs, env_state = self.reset_worlds(k_env)
        dummy = obs[0]
        params = {"actor": self.actor.init(k_a, dummy), "critic": self.critic.init(k_c, dummy)}
        return PPOState(
            params=params,
            opt_state=self.tx.init(params),
            obs_stats=RunningStats.create((obs.shape[-1],)),
            ret_stats=RunningStats.create(),
            ret_acc=jnp.zeros(obs.shape[:2]),
            env_state=env_state,
            obs=obs,
            key=key,
            update=jnp.zeros((), jnp.int32),
        )

    # -- one update -----------------------------------------------------------------
    def _rollout(self, state: PPOState):
        p = self.p

        def step(st: PPOState, _):
            key, k_act, k_env = jax.random.split(st.key, 3)
            obs_n = self.normalize(st.obs_stats, st.obs)
            out = self._dist(st.params["actor"], obs_n)
            action = self._sample(out, k_act)
            logp, _ = self._log_prob_entropy(out, action)
            value = self.critic.apply(st.params["critic"], obs_n)
            env_action = self._env_action(action)
            obs, env_state, reward, term, trunc, info = self.step_worlds(
                k_env, st.env_state, env_action
            )
            boundary = term | trunc
            active = info["active"]
            ret_stats, ret_acc, train_reward = st.ret_stats, st.ret_acc, reward
            if p.scale_rewards:
                ret_acc = ret_acc * p.gamma + reward
                ret_stats = ret_stats.update(ret_acc, active)
                train_reward = reward / jnp.sqrt(ret_stats.var + 1e-8)
                ret_acc = jnp.where(boundary, 0.0, ret_acc)
            stats = step_stats(info, reward)
            tr = Transition(
                obs=st.obs,
                obs_n=obs_n,
                action=action,
                logp=logp,
                value=value,
                reward=train_reward,
                term=term,
                boundary=boundary,
                active=active,
                final_obs=info["final_obs"],
            )
            st = st.replace(
                env_state=env_state, obs=obs, key=key, ret_stats=ret_stats, ret_acc=ret_acc
            )
            return st, (tr, stats)

        state, (traj, stats) = jax.lax.scan(step, state, None, length=p.num_steps)
        return state, traj, jax.tree_util.tree_map(jnp.sum, stats)

    def _loss(self, params, mb: Batch):
        out = self._dist(params["actor"], mb.obs_n)
        logp, entropy = self._log_prob_entropy(out, mb.action)
        values = self.critic.apply(params["critic"], mb.obs_n)
        parts = ppo_losses(
            logp,
            mb.logp,
            mb.adv,
            values,
            mb.value,
            mb.target,
            entropy,
            mb.active,
            self.p.clip_eps,
            self.p.clip_value,
        )
        loss = (
            parts["policy_loss"]
            + self.p.vf_coef * parts["value_loss"]
            - self.p.ent_coef * parts["entropy"]
        )
        return loss, dict(parts, loss=loss)

    def minibatches(self, key: jax.Array, batch: Batch) -> Batch:
        """One epoch's minibatches (num_minibatches, B / num_minibatches, ...) of the
        rollout's batch (num_steps, W, N, ...): a random permutation, cut. On several
        devices :mod:`jaxnav.distributed` replaces it with a permutation per device."""
        b, m = self.batch_size, self.p.num_minibatches
        perm = jax.random.permutation(key, b)
        flat = lambda x: x.reshape(b, *x.shape[3:])[perm]
        return jax.tree_util.tree_map(lambda x: flat(x).reshape(m, b // m, *x.shape[3:]), batch)

    def update(self, state: PPOState) -> tuple[PPOState, dict]:
        """One rollout of ``num_steps`` in every world, then the PPO epochs."""
        p = self.p
        obs_stats = state.obs_stats  # the normalization the rollout used
        state, traj, stats = self._rollout(state)
        next_values = self.critic.apply(
            state.params["critic"], self.normalize(obs_stats, traj.final_obs)
        )
        adv, target = gae(
            traj.reward,
            traj.value,
            next_values,
            traj.term,
            traj.boundary,
            p.gamma,
            p.gae_lambda,
        )
        batch = Batch(traj.obs_n, traj.action, traj.logp, traj.value, traj.active, adv, target)
        grad_fn = jax.value_and_grad(self._loss, has_aux=True)

        def minibatch(carry, mb):
            params, opt_state, stopped = carry
            (_, info), grads = grad_fn(params, mb)
            if p.target_kl is not None:  # stop before a step that overshoots the KL
                stopped = stopped | (info["approx_kl"] > 1.5 * p.target_kl)
            updates, new_opt = self.tx.update(grads, opt_state, params)
            new_params = optax.apply_updates(params, updates)
            keep = lambda old, new: jnp.where(stopped, old, new)
            params = jax.tree_util.tree_map(keep, params, new_params)
            opt_state = jax.tree_util.tree_map(keep, opt_state, new_opt)
            info["grad_norm"] = jnp.sqrt(
                sum(jnp.sum(g * g) for g in jax.tree_util.tree_leaves(grads))
            )
            return (params, opt_state, stopped), info

        def epoch(carry, key):
            return jax.lax.scan(minibatch, carry, self.minibatches(key, batch))

        key, k_epochs = jax.random.split(state.key)
        (params, opt_state, stopped), infos = jax.lax.scan(
            epoch,
            (state.params, state.opt_state, jnp.zeros((), bool)),
            jax.random.split(k_epochs, p.num_epochs),
        )
        new_stats = obs_stats.update(traj.obs, traj.active)
        metrics = jax.tree_util.tree_map(jnp.mean, infos)
        metrics.update(stats)
        metrics["early_stopped"] = stopped.astype(jnp.float32)
        metrics["value_mean"] = masked_mean(traj.value, traj.active)
        if not self.discrete:
            metrics["action_std"] = jnp.mean(jnp.exp(params["actor"]["params"]["log_std"]))
        state = state.replace(
            params=params,
            opt_state=opt_state,
            key=key,
            obs_stats=new_stats,
            update=state.update + 1,
        )
        return state, metrics
