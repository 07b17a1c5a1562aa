"""TD3 (and, with its switches off, DDPG) on the shared off-policy loop
(:mod:`jaxnav.algorithms.off_policy`: collection, n-step replay, optional
prioritization, warm-up, gradient steps).

* A deterministic actor a = tanh(mu(s)) (:class:`~jaxnav.networks.DeterministicActor`;
  the exported ``deterministic_tanh`` head) and one or two critics (``twin``): the
  target takes the minimum of the twin target critics.
* Target policy smoothing: clipped Gaussian noise (``target_noise``,
  ``target_noise_clip``) on the target actor's action; 0 turns it off.
* Delayed updates: the actor and the Polyak-averaged targets move every
  ``policy_delay`` gradient steps.
* Exploration noise: Gaussian with a std on a linear or exponential schedule
  (``noise_scale`` -> ``noise_end`` over ``noise_steps`` world steps after the warm-up),
  or decaying per world step when ``noise_decay`` is set (std = noise_scale *
  noise_decay ** step); ``noise=ou`` makes it Ornstein-Uhlenbeck (mean reversion
  ``ou_theta``, reset at each episode's end) with the same std.

:class:`TD3` reads the ``td3`` section; :class:`jaxnav.algorithms.ddpg.train.DDPG` is the
same class reading ``ddpg`` (one critic, no smoothing, no delay, per-step decay).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from jaxnav.algorithms.off_policy import (
    OffPolicyLearner,
    OffPolicyState,
    linear_or_exponential,
    masked_mean,
    polyak,
)
from jaxnav.config import Config
from jaxnav.networks import DeterministicActor, QCritic, RunningStats, encoder_kwargs
from jaxnav.networks.distributions import deterministic_action


def td3_target(
    reward: jax.Array,
    discount: jax.Array,
    terminated: jax.Array,
    next_q1: jax.Array,
    next_q2: jax.Array | None,
) -> jax.Array:
    """y = r + discount * (1 - terminated) * min(Q1', Q2') (Q1' alone without a twin)."""
    v = next_q1 if next_q2 is None else jnp.minimum(next_q1, next_q2)
    return reward + discount * (1.0 - terminated.astype(jnp.float32)) * v


def smoothed_action(key, pre_tanh: jax.Array, std: float, clip: float) -> jax.Array:
    """tanh(pre_tanh) + clip(N(0, std), -clip, clip), clipped to [-1, 1]."""
    a = jnp.tanh(pre_tanh)
    if std <= 0:
        return a
    eps = jnp.clip(std * jax.random.normal(key, a.shape), -clip, clip)
    return jnp.clip(a + eps, -1.0, 1.0)


class TD3(OffPolicyLearner):
    """See the module docstring. ``cfg`` is the whole run's Config."""

    policy_kind = "deterministic_tanh"
    section = "td3"  # the config section this learner reads

    def __init__(self, cfg: Config, env, env_params):
        t = getattr(cfg, self.section)
        if env.num_actions is not None:
            raise ValueError(f"{self.section} needs continuous actions (env.actions=continuous)")
        super().__init__(cfg, env, env_params, t)
        self.t = t
        enc = encoder_kwargs(cfg.network, env.layout)
        self.actor = DeterministicActor(2, enc)
        self.critic = QCritic(enc)
        self.critics = ("q1", "q2") if t.twin else ("q1",)
        self.tx = {
            "actor": optax.adam(
                self.learning_rate(t.actor_learning_rate or t.learning_rate, t.policy_delay)
            ),
            "critic": optax.adam(self.learning_rate(t.learning_rate)),
        }

    # -- policy -------------------------------------------------------------------------
    def act(self, actor_params, obs_stats: RunningStats, obs: jax.Array) -> jax.Array:
        """Deterministic action tanh(mu(s)) for raw observations (..., D)."""
        out = self.actor.apply(actor_params, self.normalize(obs_stats, obs))
        return deterministic_action(self.policy_kind, out)

    def noise_std(self, env_steps: jax.Array) -> jax.Array:
        """The exploration noise's std after ``env_steps`` world steps."""
        t = self.t
        after = jnp.maximum(env_steps - t.warmup_steps, 0)
        if t.noise_decay is not None:
            return t.noise_scale * jnp.power(t.noise_decay, after.astype(jnp.float32))
        return linear_or_exponential(
            t.noise_schedule, t.noise_scale, t.noise_end, t.noise_steps, after
        )

    # -- the off-policy hooks -------------------------------------------------------------
    def init_noise(self):
        if self.t.noise != "ou":
            return None
        return jnp.zeros((self.num_worlds, self.num_agents, 2))

    def init_learner(self, keys, obs, action):
        params = {"actor": self.actor.init(keys[0], obs)}
        for k, name in zip(keys[1:], self.critics):
            params[name] = self.critic.init(k, obs, action)
        opt = {
            "actor": self.tx["actor"].init(params["actor"]),
            "critic": self.tx["critic"].init({n: params[n] for n in self.critics}),
        }
        return params, dict(params), opt

    def explore(self, state: OffPolicyState, obs_n: jax.Array, key: jax.Array):
        a = jnp.tanh(self.actor.apply(state.params["actor"], obs_n))
        std = self.noise_std(state.env_steps)
        eps = jax.random.normal(key, a.shape)
        if self.t.noise == "ou":  # x <- (1 - theta) x + std sqrt(1 - (1 - theta)^2) N(0, 1)
            th = self.t.ou_theta
            noise = state.noise - th * state.noise + std * jnp.sqrt(2 * th - th * th) * eps
            return jnp.clip(a + noise, -1.0, 1.0), noise
        return jnp.clip(a + std * eps, -1.0, 1.0), state.noise

    def learn(self, state: OffPolicyState, b, weights, keys, step):
        t = self.t
        obs_n = self.normalize(state.obs_stats, b.obs)
        next_n = self.normalize(state.obs_stats, b.next_obs)
        mask = b.active.astype(jnp.float32)
        params, target = state.params, state.target

        next_a = smoothed_action(
            keys[0],
            self.actor.apply(target["actor"], next_n),
            t.target_noise,
            t.target_noise_clip,
        )
        next_q = [self.critic.apply(target[n], next_n, next_a) for n in self.critics]
        y = td3_target(b.reward, b.discount, b.term, next_q[0], next_q[1] if t.twin else None)
        y = jax.lax.stop_gradient(y)

        def critic_loss(qp):
            qs = [self.critic.apply(qp[n], obs_n, b.action) for n in self.critics]
            err = sum((q - y) ** 2 for q in qs)
            return 0.5 * masked_mean(weights * err, mask), qs[0]

        qp = {n: params[n] for n in self.critics}
        (c_loss, q1), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(qp)
        c_upd, c_opt = self.tx["critic"].update(c_grads, state.opt_state["critic"], qp)
        qp = optax.apply_updates(qp, c_upd)

        def actor_loss(ap):
            a = jnp.tanh(self.actor.apply(ap, obs_n))
            return -masked_mean(self.critic.apply(qp["q1"], obs_n, a), mask)

        a_loss, a_grads = jax.value_and_grad(actor_loss)(params["actor"])
        a_upd, a_opt_new = self.tx["actor"].update(
            a_grads, state.opt_state["actor"], params["actor"]
        )
        actor_new = optax.apply_updates(params["actor"], a_upd)
        # delayed: the actor and every target move once per policy_delay gradient steps
        due = (step + 1) % t.policy_delay == 0
        sel = lambda new, old: jax.tree_util.tree_map(lambda a, b: jnp.where(due, a, b), new, old)
        actor, a_opt = sel(actor_new, params["actor"]), sel(a_opt_new, state.opt_state["actor"])
        online = {"actor": actor, **qp}
        target = sel(polyak(target, online, t.tau), target)
        learned = {
            "params": online,
            "target": target,
            "opt_state": {"actor": a_opt, "critic": c_opt},
        }
        info = {
            "loss": c_loss + a_loss,
            "critic_loss": c_loss,
            "actor_loss": a_loss,
            "q_mean": masked_mean(q1, mask),
            "noise_std": self.noise_std(state.env_steps),
        }
        return learned, info, jax.lax.stop_gradient(q1 - y)
