"""Swept collision checks over one step.

Each robot's motion over a step is the chord p0 -> p1 (for a differential-drive arc the
chord deviates from the arc by its sagitta, v/omega*(1-cos(omega*dt/2)): 3 mm for a
TurtleBot3 burger turning at full rate with dt = 0.2 s). A robot collides if its disc
swept along the chord touches a wall or box (both reported as walls), a pillar, another
moving disc (relative motion, so two robots passing through each other between frames
are caught) or leaves the arena.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from jaxnav.sim.geometry import (
    box_edges,
    point_segment_distance_sq,
    segment_segment_distance_sq,
)
from jaxnav.sim.grid import grid_swept_hit
from jaxnav.sim.types import World

KIND_NONE, KIND_WALL, KIND_PILLAR, KIND_AGENT, KIND_PEDESTRIAN, KIND_BOUNDS = range(6)
KIND_NAMES = ("none", "wall", "pillar", "agent", "pedestrian", "bounds")


def _min_pair_distance(p0: jax.Array, p1: jax.Array, q0: jax.Array, q1: jax.Array) -> jax.Array:
    """Squared closest approach over the step of linearly moving points: (N,2) x (K,2)
    -> (N, K)."""
    d0 = p0[:, None, :] - q0[None, :, :]
    d1 = p1[:, None, :] - q1[None, :, :]
    return point_segment_distance_sq(jnp.zeros_like(d0), d0, d1)


def swept_collision(
    p0: jax.Array,
    p1: jax.Array,
    radius: jax.Array,
    world: World,
    ped_p0: jax.Array,
    ped_p1: jax.Array,
    ped_radius: jax.Array,
    ped_mask: jax.Array,
    grids: Any = None,
    agent_mask: jax.Array | None = None,
) -> jax.Array:
    """Collision kind of each robot over the step.

    Args:
        p0, p1: (N, 2) robot centres before and after the step.
        radius: (N,) robot radii.
        world: walls, pillars and bounds.
        ped_p0, ped_p1: (M, 2) pedestrian centres before and after; ped_radius (M,);
            ped_mask (M,).
        grids: the params' :class:`jaxnav.sim.grid.GridMaps`, for a map world: its
            blocked cells count as walls.
        agent_mask: (N,) bool, the robots that are there (``Agents.present``); an
            absent one is no obstacle (default: all are).

    Returns:
        (N,) int32 kind: KIND_WALL, KIND_PILLAR, KIND_AGENT, KIND_PEDESTRIAN or
        KIND_BOUNDS (first match in that order), KIND_NONE if free.
    """
    n = p0.shape[0]
    r = radius[:, None]
    seg = world.segments
    if seg.shape[0] > 0:
        # squared distances throughout: no square roots on the hot path
        dw = segment_segment_distance_sq(
            p0[:, None, :], p1[:, None, :], seg[None, :, 0:2], seg[None, :, 2:4]
        )
        wall = jnp.any((dw < r * r) & world.segment_mask[None, :], axis=-1)
    else:
        wall = jnp.zeros((n,), bool)
    if world.boxes.shape[0] > 0:  # a box is its 4 edges, plus the chord ending inside
        edges = box_edges(world.boxes)  # (K, 4, 4)
        de = segment_segment_distance_sq(
            p0[:, None, None, :],
            p1[:, None, None, :],
            edges[None, :, :, 0:2],
            edges[None, :, :, 2:4],
        )  # (N, K, 4)
        b = world.boxes[None]
        inside = jnp.all((p1[:, None] >= b[..., 0:2]) & (p1[:, None] <= b[..., 2:4]), -1)
        touch = (jnp.min(de, axis=-1) < r * r) | inside
        wall = wall | jnp.any(touch & world.box_mask[None, :], axis=-1)
    if grids is not None:
        on_map = grid_swept_hit(grids, jnp.maximum(world.grid, 0), p0, p1, radius)
        wall = wall | (on_map & (world.grid >= 0))
    circ = world.circles
    if circ.shape[0] > 0:
        dc = point_segment_distance_sq(circ[None, :, 0:2], p0[:, None, :], p1[:, None, :])
        reach = r + circ[None, :, 2]
        pillar = jnp.any((dc < reach * reach) & world.circle_mask[None, :], axis=-1)
    else:
        pillar = jnp.zeros((n,), bool)
    da = _min_pair_distance(p0, p1, p0, p1)
    not_self = ~jnp.eye(n, dtype=bool)
    if agent_mask is not None:
        not_self = not_self & agent_mask[None, :]
    agent = jnp.any((da < (r + radius[None, :]) ** 2) & not_self, axis=-1)
    if ped_p0.shape[0] > 0:
        dp = _min_pair_distance(p0, p1, ped_p0, ped_p1)
        ped = jnp.any((dp < (r + ped_radius[None, :]) ** 2) & ped_mask[None, :], axis=-1)
    else:
        ped = jnp.zeros((n,), bool)
    lo, hi = world.bounds[None, 0:2], world.bounds[None, 2:4]
    bounds = jnp.any((p1 - r < lo) | (p1 + r > hi), axis=-1)
    return jnp.select(
        [wall, pillar, agent, ped, bounds],
        [KIND_WALL, KIND_PILLAR, KIND_AGENT, KIND_PEDESTRIAN, KIND_BOUNDS],
        KIND_NONE,
    ).astype(jnp.int32)
