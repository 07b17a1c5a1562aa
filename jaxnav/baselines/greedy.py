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
    p = env.preset
    min_v = env.cfg.robot.min_v if env.cfg.robot.min_v is not None else p.min_v
    max_v = p.max_v[1]
    a0 = speed_to_action(v_frac * max_v, min_v, max_v)
    return jnp.stack([jnp.clip(a0, -1, 1), jnp.clip(gain * bearing, -1.0, 1.0)], axis=-1)
