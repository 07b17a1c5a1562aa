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
    w, steps = 16, 20
    ref_step = jax.vmap(env.step, (0, 0, 0, None))
    new_step = batched_step(env, slots=2)

    @jax.jit  # reset and 20 steps of both paths, each carrying its own state: one compile
    def both(key):
        _, state = jax.vmap(env.reset, (0, None))(jax.random.split(key, w), params)

        def body(carry, t):
            ref, new = carry
            kt = jax.random.fold_in(jax.random.PRNGKey(1), t)
            keys = jax.random.split(kt, w)
            act = jax.random.uniform(kt, (w, 1, 2), minval=-1.0, maxval=1.0)
            r = ref_step(keys, ref, act, params)
            n = new_step(keys, new, act, params)
            return (r[1], n[1]), (r, n)

        return jax.lax.scan(body, (state, state), jnp.arange(steps))[1]

    ref, new = both(jax.random.PRNGKey(0))
    for a, b in zip(jax.tree_util.tree_leaves(ref), jax.tree_util.tree_leaves(new)):
        assert a.shape[0] == steps  # every step's outputs, states included
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-6)
    finished = [int(f) for f in np.asarray(new[5]["world_done"]).sum(-1)]
    # no round, one round (1-2 worlds finishing) and several rounds (> 2) all ran
    assert 0 in finished and 1 in finished and any(f > 2 for f in finished)


def test_batched_step_without_autoreset_is_the_vmapped_step():
    cfg = jaxnav.load_config("ppo.yaml", ["env.lidar.num_beams=8", "env.autoreset=false"])
    env, params = jaxnav.make_env(cfg.env)
    keys = jax.random.split(jax.random.PRNGKey(1), 3)
    # shapes and structure only: traced, never compiled
    _, state = jax.eval_shape(jax.vmap(env.reset, (0, None)), keys, params)
    args = (keys, state, jnp.zeros((3, 1, 2)), params)
    out = jax.eval_shape(batched_step(env), *args)
    assert "world_done" not in out[5]
    assert out == jax.eval_shape(jax.vmap(env.step, (0, 0, 0, None)), *args)
    assert default_slots(3) == 3 and default_slots(64) == 4 and default_slots(4096) == 128
