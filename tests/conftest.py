"""Shared fixtures: small envs built once per session (JAX compile time dominates)."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# One persistent compilation cache for the session (fresh each run, so CI measures the
# same thing every time): tests that train the same small config several times (resume,
# interruption, seeds) and CLI subprocesses then compile each program once.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _cache = tempfile.mkdtemp(prefix="jaxnav-test-xla-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
# The tests compile far more than they compute: with XLA's backend optimizations off a
# program compiles ~2.5x faster (the SAC resume test's three programs: 29 s -> 11 s)
# and the tests' small shapes still run faster in all (tests/test_policies.py, whose
# evaluations are the heaviest compute here: 34 s -> 21 s; the whole suite from a fresh
# clone: 422 s against 589 s, the same hour). Training, evaluation and the benchmarks
# keep XLA's default; set XLA_FLAGS=--xla_backend_optimization_level=3 to test with it.
# Subprocesses (CLI tests, scaling workers) inherit it.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    _flags = os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0"
    os.environ["XLA_FLAGS"] = _flags.strip()

import jax  # noqa: E402
import pytest  # noqa: E402

import jaxnav  # noqa: E402

SMALL = [
    "env.lidar.num_beams=8",
    "env.scenario.max_circles=4",
    "env.scenario.num_circles=[1,4]",
    "env.scenario.max_segments=6",
]


@pytest.fixture(scope="session")
def small_cfg():
    return jaxnav.load_config("ppo.yaml", SMALL)


@pytest.fixture(scope="session")
def bare_env(small_cfg):
    return jaxnav.make_env(small_cfg.env, wrap=False)


@pytest.fixture(scope="session")
def bare_jitted(bare_env):
    """The bare env with its reset and step jitted once for the session: tests that only
    change params values (not shapes) share one compile."""
    env, params = bare_env
    return env, params, jax.jit(env.reset), jax.jit(env.step)


@pytest.fixture(scope="session")
def wrapped_env(small_cfg):
    env, params = jaxnav.make_env(small_cfg.env)
    return env, params, jax.jit(env.reset), jax.jit(env.step)


@pytest.fixture(scope="session")
def multi_env():
    cfg = jaxnav.load_config(
        None,
        [
            "env.num_agents=3",
            "env.dynamics=cadrl",
            "env.scenario.name=crossings",
            "env.scenario.arena=[8,8]",
            "env.lidar.num_beams=8",
            "env.observation.num_neighbors=2",
            "env.reward.preset=cadrl",
            "env.max_steps=40",
        ],
    )
    env, params = jaxnav.make_env(cfg.env)
    return env, params, jax.jit(env.reset), jax.jit(env.step)


def export_tiny_policy(out, overrides=(), seed=0):
    """Export an untrained PPO policy (12 beams, hidden [16, 16], a non-trivial
    normalizer, as tests/test_deploy.py exports them) to ``out``.npz/.json; returns the
    npz path. Only the actor is initialised: ``algo.init`` would also reset the training
    worlds, whose compile costs 10-20 s."""
    import jax.numpy as jnp

    from jaxnav.algorithms import make_algorithm
    from jaxnav.export import export_policy
    from jaxnav.networks.normalizer import RunningStats

    cfg = jaxnav.load_config(None, ["env.lidar.num_beams=12", "network.hidden=[16,16]", *overrides])
    env, params = jaxnav.make_env(cfg.env)
    algo = make_algorithm(cfg, env, params)
    actor = algo.actor.init(jax.random.PRNGKey(seed), jnp.zeros(env.obs_size))
    stats = RunningStats.create((env.obs_size,)).replace(
        mean=jnp.linspace(-0.5, 0.5, env.obs_size), var=jnp.linspace(0.5, 2.0, env.obs_size)
    )
    return export_policy(out, actor, stats, True, algo.policy_kind, cfg, env, cfg.algo)


@pytest.fixture(scope="session")
def tiny_policy(tmp_path_factory):
    """One small exported PPO policy for the robot-side tests (ROS nodes, bag tools)."""
    return export_tiny_policy(tmp_path_factory.mktemp("tiny_policy") / "policy")
