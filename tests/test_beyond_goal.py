"""env.observation.hide_beyond_goal: the lidar returns beyond the goal read max range."""

import math

import jax
import jax.numpy as jnp
import numpy as np

import jaxnav
from jaxnav.sim.observation import ObsLayout, hide_beyond_goal
from jaxnav.sim.raycast import beam_offsets

MAX_RANGE = 4.0


def _obs(layout, scans_m, goal_dist, goal_bearing, radius):
    """(1, D) observation with lidar frames ``scans_m`` (F, B) metres and the goal and
    own radius set; everything else zero (the edit reads nothing else)."""
    s = layout.slices
    obs = np.zeros((1, layout.size), np.float32)
    obs[0, slice(*s["lidar"])] = np.asarray(scans_m, np.float32).reshape(-1) / MAX_RANGE
    g = s["goal"][0]
    obs[0, g : g + 3] = goal_dist, math.cos(goal_bearing), math.sin(goal_bearing)
    obs[0, s["self"][0]] = radius
    return obs


def test_hand_computed_cases():
    """8 beams 45 degrees apart from -180 (index 4 looks ahead), goal 1 m ahead, own
    radius 0.3 m: a beam within the cone hides a return beyond 1.3 m and keeps a nearer
    one; a beam outside the cone keeps every return; NaN (an invalid reading) stays."""
    layout = ObsLayout(8, 2, 0)
    angles = beam_offsets(8, jnp.float32(2 * math.pi))
    nan = float("nan")
    #         -180  -135  -90   -45   0     45    90    135 degrees
    old = [3.0, 3.0, 3.0, 3.0, 1.2, 1.4, 3.0, 3.0]
    new = [3.5, 0.5, 2.0, 1.29, 3.0, nan, 0.4, 1.0]
    obs = _obs(layout, [old, new], 1.0, 0.0, 0.3)
    got = np.asarray(hide_beyond_goal(jnp.asarray(obs), layout, angles, math.radians(50), 4.0))
    want_m = np.array(
        [
            [3.0, 3.0, 3.0, 4.0, 1.2, 4.0, 3.0, 3.0],  # -45: 3 > 1.3 hidden; 0: 1.2 kept
            [3.5, 0.5, 2.0, 1.29, 4.0, nan, 0.4, 1.0],  # 0: 3 hidden; 45: NaN kept
        ]
    )
    lo, hi = layout.slices["lidar"]
    np.testing.assert_allclose(got[0, lo:hi], want_m.reshape(-1) / MAX_RANGE, atol=1e-6)
    np.testing.assert_array_equal(got[0, hi:], obs[0, hi:])  # the rest untouched
    # the cone follows the goal: goal 2 m to the left (90 degrees), cone 30 degrees
    obs = _obs(layout, [old, new], 2.0, math.pi / 2, 0.3)
    got = np.asarray(hide_beyond_goal(jnp.asarray(obs), layout, angles, math.radians(30), 4.0))
    want_m[:, 6] = [4.0, 0.4]  # 90: 3 > 2.3 hidden, 0.4 kept
    want_m[1, 4] = 3.0  # ahead is now outside the cone
    want_m[0, [3, 5]] = [3.0, 1.4]
    np.testing.assert_allclose(got[0, lo:hi], want_m.reshape(-1) / MAX_RANGE, atol=1e-6)


def test_the_wrapper_edits_what_the_sensors_return():
    """In the wrapper stack the edit comes after the sensor noise: the observation is
    the noisy one with its own (noisy) returns beyond its (noisy) goal hidden."""
    over = [
        "env.lidar.num_beams=12",
        "env.sensors.range_noise=[0.05,0.02]",
        "env.sensors.odom_noise=0.05",
    ]
    plain = jaxnav.load_config(None, over).env
    hiding = jaxnav.load_config(None, [*over, "env.observation.hide_beyond_goal=60"]).env
    key = jax.random.PRNGKey(4)
    env, params = jaxnav.make_env(plain)
    obs, _ = jax.jit(env.reset)(key, params)
    env_h, params_h = jaxnav.make_env(hiding)
    got, _ = jax.jit(env_h.reset)(key, params_h)
    angles = beam_offsets(12, params.lidar.fov)
    want = hide_beyond_goal(
        obs, env.unwrapped.layout, angles, math.radians(60), params.lidar.max_range
    )
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), atol=1e-6)
    assert not np.allclose(np.asarray(got), np.asarray(obs))  # something was hidden
