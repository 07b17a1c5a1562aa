"""Greedy-to-goal: turn towards the goal, drive when facing it. Ignores obstacles."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.sim.dynamics import speed_to_action
from jaxnav.sim.env import NavEnv


def greedy_action(env: NavEnv, obs: jax.Array, gain: float = 2.0) -> jax.Array:
    """Actions (N, 2) in [-1, 1] (continuous envs only) from observations (N, obs_dim).

    Differential drive: omega proportional to the goal bearing, speed proportional to
    how squarely the robot faces the goal. Holonomic: straight at the goal.
    """
    if env.actions != "continuous":
        raise ValueError("greedy_action needs env.actions=continuous")
    lo, _ = env.layout.slices["goal"]
    cos_b, sin_b = obs[:, lo + 1], obs[:, lo + 2]
    if env.kind == "holonomic":
        return jnp.stack([cos_b, sin_b], axis=-1)
    bearing = jnp.arctan2(sin_b, cos_b)
    v_frac = jnp.maximum(cos_b, 0.0) ** 4  # slow down unless facing the goal
    robot = env.robot  # the preset with the config's env.robot overrides
    max_v = robot.max_v[1]
    a0 = speed_to_action(v_frac * max_v, robot.min_v, max_v)
    return jnp.stack([jnp.clip(a0, -1, 1), jnp.clip(gain * bearing, -1.0, 1.0)], axis=-1)
