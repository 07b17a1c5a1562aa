"""The batch-level autoreset gives what the vmapped AutoReset wrapper gives."""

import jax
import jax.numpy as jnp
import numpy as np

import jaxnav
from jaxnav.wrappers.batched import batched_step, default_slots


def test_batched_step_matches_the_vmapped_autoreset_on_both_paths():
    cfg = jaxnav.load_config(
        "ppo.yaml",
        [
            "env.lidar.num_beams=8",
            "env.max_steps=12",
            "env.scenario.num_circles=[6,8]",
            "env.robot.max_v=[1.0,1.0]",
            "env.sensors.range_noise=[0.01,0.02]",
        ],
    )
    env, params = jaxnav.make_env(cfg.env)
    w = 16
    ref_step = jax.jit(jax.vmap(env.step, (0, 0, 0, None)))
    new_step = jax.jit(batched_step(env, slots=2))
    obs, state = jax.vmap(env.reset, (0, None))(jax.random.split(jax.random.PRNGKey(0), w), params)
    ref = new = (obs, state)
    finished = []
    for t in range(20):
        kt = jax.random.fold_in(jax.random.PRNGKey(1), t)
        keys = jax.random.split(kt, w)
        act = jax.random.uniform(kt, (w, 1, 2), minval=-1.0, maxval=1.0)
        r = ref_step(keys, ref[1], act, params)
        n = new_step(keys, new[1], act, params)
        for a, b in zip(jax.tree_util.tree_leaves(r), jax.tree_util.tree_leaves(n)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-6)
        finished.append(int(n[5]["world_done"].sum()))
        ref, new = (r[0], r[1]), (n[0], n[1])
    # no round, one round (1-2 worlds finishing) and several rounds (> 2) all ran
    assert 0 in finished and 1 in finished and any(f > 2 for f in finished)


def test_batched_step_without_autoreset_is_the_vmapped_step():
    cfg = jaxnav.load_config("ppo.yaml", ["env.lidar.num_beams=8", "env.autoreset=false"])
    env, params = jaxnav.make_env(cfg.env)
    obs, state = jax.vmap(env.reset, (0, None))(jax.random.split(jax.random.PRNGKey(0), 3), params)
    keys = jax.random.split(jax.random.PRNGKey(1), 3)
    out = batched_step(env)(keys, state, jnp.zeros((3, 1, 2)), params)
    assert "world_done" not in out[5]
    assert default_slots(3) == 3 and default_slots(64) == 4 and default_slots(4096) == 128
