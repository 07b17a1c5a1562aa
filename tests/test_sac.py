import math
from types import SimpleNamespace
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.algorithms.replay import ReplayBuffer
from jaxnav.algorithms.sac.losses import (
    alpha_loss,
    critic_target,
    piecewise_alpha,
    squashed_log_prob,
)
from jaxnav.algorithms.sac.train import SAC
from jaxnav.runner import run_training
from tests.probe_envs import ProbeEnv


def test_squashed_log_prob_matches_change_of_variables():
    rng = np.random.default_rng(0)
    mean, log_std = rng.normal(size=2), rng.normal(size=2) * 0.5
    u = rng.normal(size=(100, 2)) * 3
    got = np.asarray(
        squashed_log_prob(
            jnp.asarray(u, jnp.float32),
            jnp.asarray(mean, jnp.float32),
            jnp.asarray(log_std, jnp.float32),
        )
    )
    std = np.exp(log_std)
    gauss = (-0.5 * ((u - mean) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)).sum(-1)
    want = gauss - np.log(1 - np.tanh(u) ** 2).sum(-1)
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-3)


def test_squashed_density_integrates_to_one():
    # 1D: p(a) = exp(log pi(a)) over a in (-1, 1) must integrate to 1
    a = np.linspace(-1 + 1e-6, 1 - 1e-6, 200001)
    u = np.arctanh(a)
    logp = np.asarray(
        squashed_log_prob(jnp.asarray(u[:, None]), jnp.array([0.3]), jnp.array([-0.2]))
    )
    assert np.trapezoid(np.exp(logp), a) == pytest.approx(1.0, abs=2e-3)


def test_log_prob_finite_at_the_bounds():
    u = jnp.array([[40.0, -40.0], [15.0, 0.0]])
    lp = squashed_log_prob(u, jnp.zeros(2), jnp.zeros(2))
    assert np.isfinite(np.asarray(lp)).all()
    g = jax.grad(lambda m: squashed_log_prob(u, m, jnp.zeros(2)).sum())(jnp.zeros(2))
    assert np.isfinite(np.asarray(g)).all()


def test_critic_target_with_and_without_termination():
    y = critic_target(
        jnp.array([1.0, 1.0]),
        jnp.array([0.9, 0.9]),
        jnp.array([False, True]),
        jnp.array([2.0, 2.0]),
        jnp.array([3.0, 3.0]),
        jnp.array([-1.0, -1.0]),
        jnp.float32(0.5),
    )
    # min(2, 3) - 0.5 * (-1) = 2.5; bootstrapped 1 + 0.9 * 2.5, terminal 1
    np.testing.assert_allclose(np.asarray(y), [1.0 + 0.9 * 2.5, 1.0], rtol=1e-6)


def test_alpha_update_direction():
    grad = lambda logp: float(
        jax.grad(alpha_loss)(jnp.float32(0.0), jnp.full(4, logp), -2.0, jnp.ones(4, bool))
    )
    # target entropy -2; entropy 4 (logp -4) is above it: alpha should fall (grad > 0)
    assert grad(-4.0) > 0
    # entropy -3 (logp 3) is below it: alpha should rise
    assert grad(3.0) < 0


def test_piecewise_alpha_schedule():
    f = lambda s: float(piecewise_alpha(jnp.int32(s), (5000, 15000), (0.1, 0.03, 0.01)))
    got = [f(s) for s in (0, 4999, 5000, 14999, 15000, 10**6)]
    assert got == pytest.approx([0.1, 0.1, 0.03, 0.03, 0.01, 0.01])


def test_buffer_wraparound_and_sampling_from_filled_slots():
    buf = ReplayBuffer.create(5, {"x": jnp.zeros(())})
    buf = buf.add({"x": jnp.arange(1.0, 4.0)})
    assert int(buf.size) == 3 and int(buf.ptr) == 3
    samples = np.asarray(buf.sample(jax.random.PRNGKey(0), 1000)[0]["x"])
    assert set(np.unique(samples)) == {1.0, 2.0, 3.0}  # never the empty slots
    buf = buf.add({"x": jnp.arange(4.0, 8.0)})  # 4 more: wraps, overwriting 1 and 2
    assert int(buf.size) == 5 and int(buf.ptr) == 2
    np.testing.assert_array_equal(np.asarray(buf.data["x"]), [6.0, 7.0, 3.0, 4.0, 5.0])


def test_buffer_holds_any_pytree_transition():
    class Tr(NamedTuple):
        x: jax.Array
        i: jax.Array

    buf = ReplayBuffer.create(4, Tr(jnp.zeros(2), jnp.zeros((), jnp.int32)))
    buf = buf.add(Tr(jnp.arange(6.0).reshape(3, 2), jnp.arange(3)))
    got, _, _ = buf.sample(jax.random.PRNGKey(0), 16)
    assert isinstance(got, Tr) and got.x.shape == (16, 2) and got.i.dtype == jnp.int32
    # the leaves of one slot are drawn together
    np.testing.assert_array_equal(np.asarray(got.x[:, 0]), 2.0 * np.asarray(got.i))


PROBE = [
    "algo=sac",
    "env.num_worlds=8",
    "sac.batch_size=64",
    "sac.warmup_steps=64",
    "sac.gradient_steps=2",
    "sac.buffer_size=4096",
    "network.hidden=[32,32]",
    "sac.learning_rate=3e-3",
    "train.updates_per_chunk=100",
]


def _train_probe(env, extra=(), chunks=5):
    cfg = jaxnav.load_config(None, [*PROBE, *extra])
    sac = SAC(cfg, env, None)
    state = sac.init(jax.random.PRNGKey(0))
    chunk = jax.jit(sac.chunk)
    for _ in range(chunks):
        state, metrics = chunk(state)
    return sac, state, metrics


def test_probe_one_step_goal_and_q_value():
    obs_fn = lambda k: jnp.where(jax.random.bernoulli(k), 1.0, -1.0)[None]
    env = ProbeEnv(obs_fn, lambda o, a: 1.0 - (a[0] - 0.5 * o[0]) ** 2 - a[1] ** 2)
    sac, state, _ = _train_probe(env, ["sac.alpha=fixed", "sac.init_alpha=0.01"])
    for s in (1.0, -1.0):
        a = sac.act(state.params["actor"], state.obs_stats, jnp.array([s]))
        assert float(a[0]) == pytest.approx(0.5 * s, abs=0.15) and abs(float(a[1])) < 0.15
        q = sac.critic.apply(state.params["q1"], sac.normalize(state.obs_stats, jnp.array([s])), a)
        assert float(q) == pytest.approx(1.0, abs=0.15)  # one step: Q = r


def test_actions_pinned_at_the_bounds_stay_finite():
    # reward grows with a0 without limit: the policy pushes tanh to +1 for many updates
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 10.0 * a[0], length=3, truncate=True)
    sac, state, metrics = _train_probe(env, chunks=8)
    leaves = jax.tree_util.tree_leaves(state.params)
    assert all(np.isfinite(np.asarray(x)).all() for x in leaves)
    assert np.isfinite(np.asarray(metrics["loss"])).all()
    a = sac.act(state.params["actor"], state.obs_stats, jnp.ones(1))
    assert float(a[0]) > 0.95


def test_sac_resume_with_buffer_reproduces_the_run(tmp_path):
    common = [
        "algo=sac",
        "ppo.anneal_lr=false",
        "sac.warmup_steps=64",
        "sac.batch_size=32",
        "sac.buffer_size=1024",
        "sac.checkpoint_buffer=true",
        "sac.n_step=2",
    ]
    full, half = tmp_path / "full", tmp_path / "half"
    cfg = lambda run, *x: jaxnav.load_config("smoke.yaml", [*common, f"train.run_dir={run}", *x])
    assert run_training(cfg(full), full) == 0
    assert run_training(cfg(half, "train.total_steps=256"), half) == 0
    assert run_training(cfg(half, "train.resume=true"), half, resume=True) == 0
    from jaxnav.deploy import load_policy

    a, b = load_policy(full / "policy.npz"), load_policy(half / "policy.npz")
    for k in a.w:
        np.testing.assert_array_equal(a.w[k], b.w[k])
    obs = np.random.default_rng(0).normal(size=(8, a.obs_dim)).astype(np.float32)
    assert np.abs(a.act(obs)).max() <= 1.0 and math.isfinite(float(np.sum(a.act(obs))))


def test_registry_and_the_shared_learner_interface():
    from jaxnav.algorithms import learner_class, make_algorithm
    from jaxnav.algorithms.base import BaseLearner, Learner
    from jaxnav.algorithms.ppo.train import PPO

    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 1.0)
    sac = make_algorithm(jaxnav.load_config(None, PROBE), env, None)
    ppo = make_algorithm(jaxnav.load_config(None, []), env, None)
    assert isinstance(sac, SAC) and isinstance(ppo, PPO)
    assert isinstance(sac, Learner) and isinstance(ppo, Learner)
    assert ppo.describe(None) is None
    state = SimpleNamespace(buffer=ReplayBuffer.create(2**18, {"x": jnp.zeros(2)}))
    assert sac.describe(state) == (
        "replay buffer: 4,096 transitions per seed, 2 MiB (left out of checkpoints)"
    )
    choices = r"\['ddpg', 'dqn', 'ppo', 'sac', 'td3'\]"
    with pytest.raises(ValueError, match=rf"unknown algorithm 'a2c': choose from {choices}"):
        learner_class("a2c")
    for name in ("dqn", "td3", "ddpg"):  # every registered learner implements the protocol
        assert issubclass(learner_class(name), BaseLearner)
