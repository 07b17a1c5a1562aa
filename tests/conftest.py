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
