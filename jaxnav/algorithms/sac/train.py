"""SAC on the vectorized simulator, on the shared off-policy loop
(:mod:`jaxnav.algorithms.off_policy`: collection, n-step replay, warm-up, gradient
steps). This module holds only SAC's networks and losses: a tanh-squashed Gaussian
actor, twin critics with Polyak-averaged targets and the temperature (auto-tuned, fixed
or scheduled). Transitions store the true next observation (``final_obs`` on
autoreset) and the ``terminated`` flag, so timeouts bootstrap and collisions do not.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import optax

from jaxnav.algorithms.off_policy import OffPolicyLearner, OffPolicyState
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

SACState = OffPolicyState  # SAC keeps no state of its own beyond the shared one


class SAC(OffPolicyLearner):
    """See the module docstring. ``cfg`` is the whole run's Config."""

    policy_kind = "tanh_gaussian"

    def __init__(self, cfg: Config, env, env_params):
        s = cfg.sac
        super().__init__(cfg, env, env_params, s)
        self.s = s
        self.target_entropy = -2.0 if s.target_entropy is None else s.target_entropy
        enc = encoder_kwargs(cfg.network, env.layout)
        self.actor = TanhGaussianActor(2, enc)
        self.critic = QCritic(enc)
        lr = self.learning_rate(s.learning_rate)  # the temperature keeps a constant rate
        self.tx = {
            "actor": optax.adam(lr),
            "critic": optax.adam(lr),
            "alpha": optax.adam(s.learning_rate),
        }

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

    # -- the off-policy hooks -------------------------------------------------------
    def init_learner(self, keys, d, a):
        k_a, k_1, k_2 = keys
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
        return params, {"q1": params["q1"], "q2": params["q2"]}, opt

    def explore(self, state: SACState, obs_n: jax.Array, key: jax.Array):
        action, _ = self._policy(state.params["actor"], obs_n, key)
        return action, state.noise

    def learn(self, state: SACState, b, weights, keys, step):
        s = self.s
        k_next, k_new = keys
        obs_n = self.normalize(state.obs_stats, b.obs)
        next_n = self.normalize(state.obs_stats, b.next_obs)
        mask = b.active.astype(jnp.float32)
        count = jnp.maximum(jnp.sum(mask), 1.0)
        weighted = mask * weights  # importance weights (1 without prioritized replay)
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
            return 0.5 * jnp.sum(weighted * ((q1 - y) ** 2 + (q2 - y) ** 2)) / count, q1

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
        info["loss"] = c_loss + a_loss
        td = jax.lax.stop_gradient(q1 - y)
        return learned, info, td
