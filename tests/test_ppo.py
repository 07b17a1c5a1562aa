import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.algorithms.ppo.losses import gae, ppo_losses
from jaxnav.algorithms.ppo.train import PPO
from tests.probe_envs import ProbeEnv


def test_gae_hand_computed_with_truncation_and_termination():
    # step 0 ordinary, step 1 truncated (bootstrap from its final_obs value 9.0),
    # step 2 terminated (no bootstrap)
    adv, target = gae(
        jnp.array([1.0, 2.0, 3.0]),
        jnp.array([0.5, 0.6, 0.7]),
        jnp.array([0.6, 9.0, 0.8]),
        jnp.array([False, False, True]),
        jnp.array([False, True, True]),
        gamma=0.9,
        lam=0.8,
    )
    # delta2 = 3 - 0.7; delta1 = 2 + 0.9*9 - 0.6; delta0 = 1 + 0.9*0.6 - 0.5
    # adv0 = delta0 + 0.9*0.8*adv1 (the recursion stops at the boundary after step 1)
    np.testing.assert_allclose(np.asarray(adv), [1.04 + 0.72 * 9.5, 9.5, 2.3], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(target), np.asarray(adv) + [0.5, 0.6, 0.7], rtol=1e-6)


def test_ppo_losses_on_a_tiny_batch():
    args = dict(
        logp=jnp.log(jnp.array([1.5, 0.5])),
        old_logp=jnp.zeros(2),
        advantages=jnp.array([1.0, -1.0]),
        values=jnp.array([1.0, 2.0]),
        old_values=jnp.array([0.0, 2.0]),
        targets=jnp.array([0.5, 3.0]),
        entropy=jnp.array([0.3, 0.1]),
        clip_eps=0.2,
        clip_value=True,
        normalize_advantages=False,
    )
    out = ppo_losses(mask=jnp.array([True, True]), **args)
    # surrogates: min(1.5, 1.2) = 1.2 and min(-0.5, -0.8) = -0.8
    assert float(out["policy_loss"]) == pytest.approx(-0.2, abs=1e-6)
    # value errors 0.25 and 1; the clipped value 0.2 gives 0.09 < 0.25: unclipped wins
    assert float(out["value_loss"]) == pytest.approx(0.5 * 0.625, abs=1e-6)
    assert float(out["entropy"]) == pytest.approx(0.2, abs=1e-6)
    assert float(out["clip_fraction"]) == pytest.approx(1.0)
    masked = ppo_losses(mask=jnp.array([True, False]), **args)
    assert float(masked["policy_loss"]) == pytest.approx(-1.2, abs=1e-6)
    assert float(masked["value_loss"]) == pytest.approx(0.125, abs=1e-6)
    # clipped value loss: a value moving far from old_values is held back
    far = ppo_losses(**{**args, "values": jnp.array([0.0, 5.0]), "mask": jnp.array([False, True])})
    assert float(far["value_loss"]) == pytest.approx(0.5 * max(4.0, 0.64), abs=1e-6)


PROBE_CFG = [
    "env.num_worlds=16",
    "ppo.num_steps=16",
    "ppo.num_minibatches=2",
    "network.hidden=[32]",
    "ppo.learning_rate=3e-3",
    "ppo.anneal_lr=false",
    "train.updates_per_chunk=10",
]


def _train_probe(env, extra=(), chunks=4):
    cfg = jaxnav.load_config(None, [*PROBE_CFG, *extra])
    ppo = PPO(cfg, env, None)
    state = ppo.init(jax.random.PRNGKey(0))
    chunk = jax.jit(ppo.chunk)
    for _ in range(chunks):
        state, _ = chunk(state)
    return ppo, state


def _value(ppo, state, obs):
    return float(ppo.critic.apply(state.params["critic"], ppo.normalize(state.obs_stats, obs)))


def test_probe_constant_reward_value():
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 1.0)
    ppo, state = _train_probe(env)
    assert _value(ppo, state, jnp.ones(1)) == pytest.approx(1.0, abs=0.1)


def test_probe_truncation_bootstraps_from_final_obs():
    # reward 1 forever, cut by a time limit every 5 steps: V = 1 / (1 - gamma) = 10;
    # treating truncation as termination would give about 4.1
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 1.0, length=5, truncate=True)
    ppo, state = _train_probe(env, ["ppo.gamma=0.9", "ppo.clip_value=false"], chunks=8)
    assert _value(ppo, state, jnp.ones(1)) == pytest.approx(10.0, abs=1.0)


def test_probe_two_armed_bandit_picks_better_arm():
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: jnp.where(a == 1, 1.0, 0.0), num_actions=2)
    ppo, state = _train_probe(env, ["ppo.ent_coef=0.0"])
    logits = ppo.actor.apply(state.params["actor"], ppo.normalize(state.obs_stats, jnp.ones(1)))
    assert float(jax.nn.softmax(logits)[1]) > 0.9


def test_probe_one_step_goal_continuous():
    # the observed sign says where the goal is: the best action is a0 = 0.5 * sign
    obs_fn = lambda k: jnp.where(jax.random.bernoulli(k), 1.0, -1.0)[None]
    env = ProbeEnv(obs_fn, lambda o, a: -((a[0] - 0.5 * o[0]) ** 2) - a[1] ** 2)
    ppo, state = _train_probe(env, chunks=6)
    for s in (1.0, -1.0):
        a = ppo.act(state.params["actor"], state.obs_stats, jnp.array([s]))
        assert float(a[0]) == pytest.approx(0.5 * s, abs=0.15)
        assert abs(float(a[1])) < 0.15


def test_disc_action_bound_keeps_the_direction():
    from types import SimpleNamespace

    from jaxnav.networks.distributions import deterministic_action

    a = jnp.array([[3.0, 4.0], [0.3, -0.4], [-6.0, 0.0]])
    disc = np.array([[0.6, 0.8], [0.3, -0.4], [-1.0, 0.0]])  # |a| > 1 scaled to 1
    box = np.array([[1.0, 1.0], [0.3, -0.4], [-1.0, 0.0]])  # (3, 4) turned to 45 degrees
    for bound, want in (("disc", disc), ("box", box)):
        learner = SimpleNamespace(discrete=False, p=SimpleNamespace(action_bound=bound))
        np.testing.assert_allclose(PPO._env_action(learner, a), want, rtol=1e-6)
    out = (a, jnp.zeros(2))
    np.testing.assert_allclose(deterministic_action("gaussian_disc", out), disc, rtol=1e-6)
    np.testing.assert_allclose(deterministic_action("gaussian", out), box, rtol=1e-6)
