"""DQN on a discrete action set (``env.actions=discrete5`` or ``discrete11``), on the
shared off-policy loop (:mod:`jaxnav.algorithms.off_policy`: collection, n-step
replay, optional prioritization, warm-up, gradient steps).

* Q-network :class:`~jaxnav.networks.QNetwork`, dueling (``dqn.dueling``: value and
  advantage heads) or plain; Huber loss on the n-step TD error, global-norm clipping.
* Target network: Polyak-averaged every ``dqn.target_update_every`` gradient steps
  (``dqn.tau=1``: a hard copy). Double DQN (``dqn.double``): the online network picks
  the next action, the target network rates it. ``dqn.anneal_lr``: the learning rate
  falls linearly to 0 over the run.
* Epsilon-greedy exploration, epsilon falling linearly or exponentially from
  ``epsilon_start`` to ``epsilon_end`` over ``epsilon_steps`` world steps after the
  warm-up (uniform random actions).
* Timeouts bootstrap, collisions and goals do not (the shared ``term`` flag); with
  several agents one parameter-shared network acts for each.

The exported policy is the ``categorical`` head over Q-values: a dueling network is
folded into one equivalent layer (:func:`~jaxnav.networks.fold_dueling`), so
``jaxnav.deploy``, ONNX export and evaluation run it like any categorical actor.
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
from jaxnav.networks import CategoricalActor, QNetwork, RunningStats, encoder_kwargs, fold_dueling
from jaxnav.networks.distributions import deterministic_action


def dqn_target(
    reward: jax.Array,
    discount: jax.Array,
    terminated: jax.Array,
    next_q_target: jax.Array,
    next_q_online: jax.Array | None,
) -> jax.Array:
    """y = r + discount * (1 - terminated) * Q_target(s', a*), a* = argmax of the online
    network's Q(s', .) (Double DQN) or of the target's (``next_q_online`` None)."""
    pick = next_q_target if next_q_online is None else next_q_online
    best = jnp.argmax(pick, axis=-1)
    v = jnp.take_along_axis(next_q_target, best[..., None], axis=-1)[..., 0]
    return reward + discount * (1.0 - terminated.astype(jnp.float32)) * v


def huber(x: jax.Array, delta: float) -> jax.Array:
    a = jnp.abs(x)
    return jnp.where(a <= delta, 0.5 * x * x, delta * (a - 0.5 * delta))


class DQN(OffPolicyLearner):
    """See the module docstring. ``cfg`` is the whole run's Config."""

    policy_kind = "categorical"

    def __init__(self, cfg: Config, env, env_params):
        d = cfg.dqn
        if env.num_actions is None:
            raise ValueError("dqn needs discrete actions (env.actions=discrete5 or discrete11)")
        super().__init__(cfg, env, env_params, d)
        self.d = d
        enc = encoder_kwargs(cfg.network, env.layout)
        self.qnet = QNetwork(env.num_actions, enc, d.dueling)
        self.policy_net = CategoricalActor(env.num_actions, enc)  # the folded Q head
        lr = self.learning_rate(d.learning_rate)
        self.tx = optax.chain(optax.clip_by_global_norm(d.max_grad_norm), optax.adam(lr))

    # -- policy -------------------------------------------------------------------------
    def policy_params(self, state: OffPolicyState):
        """(the Q-network as one ``logits`` head, observation statistics)."""
        return fold_dueling(state.params["q"]), state.obs_stats

    def act(self, actor_params, obs_stats: RunningStats, obs: jax.Array) -> jax.Array:
        """Greedy action (argmax Q) for raw observations (..., D)."""
        q = self.policy_net.apply(actor_params, self.normalize(obs_stats, obs))
        return deterministic_action(self.policy_kind, q)

    def epsilon(self, env_steps: jax.Array) -> jax.Array:
        d = self.d
        t = jnp.maximum(env_steps - d.warmup_steps, 0)
        return linear_or_exponential(
            d.epsilon_schedule, d.epsilon_start, d.epsilon_end, d.epsilon_steps, t
        )

    # -- the off-policy hooks -------------------------------------------------------------
    def init_learner(self, keys, obs, action):
        q = self.qnet.init(keys[0], obs)
        return {"q": q}, {"q": q}, {"q": self.tx.init(q)}

    def explore(self, state: OffPolicyState, obs_n: jax.Array, key: jax.Array):
        k_eps, k_rand = jax.random.split(key)
        greedy = jnp.argmax(self.qnet.apply(state.params["q"], obs_n), axis=-1)
        random = jax.random.randint(k_rand, greedy.shape, 0, self.num_actions)
        explore = jax.random.uniform(k_eps, greedy.shape) < self.epsilon(state.env_steps)
        return jnp.where(explore, random, greedy), state.noise

    def learn(self, state: OffPolicyState, b, weights, keys, step):
        d = self.d
        obs_n = self.normalize(state.obs_stats, b.obs)
        next_n = self.normalize(state.obs_stats, b.next_obs)
        params = state.params["q"]
        next_t = self.qnet.apply(state.target["q"], next_n)
        next_o = self.qnet.apply(params, next_n) if d.double else None
        y = jax.lax.stop_gradient(dqn_target(b.reward, b.discount, b.term, next_t, next_o))
        mask = b.active.astype(jnp.float32)

        def loss_fn(p):
            q_all = self.qnet.apply(p, obs_n)
            q = jnp.take_along_axis(q_all, b.action[:, None].astype(jnp.int32), axis=-1)[:, 0]
            td = q - y
            return masked_mean(weights * huber(td, d.huber_delta), mask), (q, td)

        (loss, (q, td)), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
        upd, opt = self.tx.update(grads, state.opt_state["q"], params)
        params = optax.apply_updates(params, upd)
        due = (step + 1) % d.target_update_every == 0
        moved = polyak(state.target["q"], params, d.tau)
        target = jax.tree_util.tree_map(lambda a, b: jnp.where(due, a, b), moved, state.target["q"])
        learned = {"params": {"q": params}, "target": {"q": target}, "opt_state": {"q": opt}}
        info = {
            "loss": loss,
            "q_loss": loss,
            "q_mean": masked_mean(q, mask),
            "epsilon": self.epsilon(state.env_steps),
        }
        return learned, info, jax.lax.stop_gradient(td)
