"""Geodesic distance to a goal: the length of the shortest collision-free way there.

A straight-line progress reward has local minima behind walls: in a corridor or a room
whose door faces away, every way out first moves away from the goal, so a robot learns
to wait in front of the wall (the shipped generalist's corridor timeouts, RESULTS round
6). The ``geodesic`` reward term pays progress along the shortest way instead, a
potential without those minima.

At reset each robot gets a distance field over its world: a grid of ``cells x cells``
square cells from the corner of ``World.bounds``, the longer side spanning ``cells``
(so the cell size follows the arena: 6 m / 48 = 12.5 cm; square, because oblong cells
bend the grid's diagonals off 45 degrees and so lengthen its paths). A cell is free when
a disc of the robot's radius plus half a cell fits at its centre
(:func:`jaxnav.scenarios.common.clear_of_world`), so a step between two free
neighbours keeps the robot's radius clear all the way (a wall thinner than a cell
between two centres cannot be stepped through); a diagonal step needs all four cells
around it free. Each free cell holds the length of the shortest such path to the goal:
Bellman-Ford on the grid, a ``lax.while_loop`` of 8 shifted minima until nothing
changes, so it vectorizes over robots and worlds. An 8-connected path overestimates a
straight segment by at most 8% (at 22.5 degrees off the grid axes).

:func:`lookup` reads the field at any point bilinearly from the 4 surrounding cell
centres; where one of them is blocked, as the least ``field + straight distance`` over
the free ones; near the goal, as the straight distance (0 at the goal). ``inf`` where
the point is cut off from the goal at this resolution.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.scenarios.common import clear_of_world
from jaxnav.sim.geometry import norm
from jaxnav.sim.types import World

# (row, column) steps of the 8-connected grid; rows run along y, columns along x
_STEPS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))
# cells whose centre lies within this many cell sides of the goal start at their straight
# distance (a cell diagonal and a half: the goal's own cell and its neighbours)
_SEED = 1.5 * 2.0**0.5


def _cell_size(world: World, cells: int) -> jax.Array:
    """() m, the side of a cell."""
    return jnp.max(world.bounds[2:4] - world.bounds[0:2]) / cells


def cell_centres(world: World, cells: int) -> jax.Array:
    """(cells, cells, 2) m, cell centres; [row, col] is (x of col, y of row)."""
    i = (jnp.arange(cells, dtype=jnp.float32) + 0.5) * _cell_size(world, cells)
    x, y = world.bounds[0] + i, world.bounds[1] + i
    return jnp.stack(jnp.meshgrid(x, y, indexing="xy"), axis=-1)


def _shift(a: jax.Array, di: int, dj: int, fill) -> jax.Array:
    """out[i, j] = a[i + di, j + dj], ``fill`` outside."""
    h, w = a.shape
    p = jnp.pad(a, 1, constant_values=fill)
    return p[1 + di : 1 + di + h, 1 + dj : 1 + dj + w]


def distance_field(
    world: World, goal: jax.Array, radius: jax.Array, cells: int, grids=None
) -> jax.Array:
    """(cells, cells) m, geodesic distance from each cell centre to ``goal`` (2,) for a
    disc of ``radius`` (m); ``inf`` at blocked or unreachable cells."""
    centres = cell_centres(world, cells)
    d = _cell_size(world, cells)
    free = clear_of_world(world, centres, jnp.full(centres.shape[:2], radius + 0.5 * d), grids)
    to_goal = norm(centres - goal)
    # seed: free cells near the goal (see _SEED), straight there
    field = jnp.where(free & (to_goal <= _SEED * d), to_goal, jnp.inf)
    steps = []
    for di, dj in _STEPS:
        cost = d * (2.0**0.5 if di and dj else 1.0)
        ok = free & _shift(free, di, dj, False)
        if di and dj:  # a diagonal move needs both sides it passes free
            ok = ok & _shift(free, di, 0, False) & _shift(free, 0, dj, False)
        steps.append((di, dj, cost, ok))

    def relax(carry):
        f, _, n = carry
        new = f
        for di, dj, cost, ok in steps:
            new = jnp.minimum(new, jnp.where(ok, _shift(f, di, dj, jnp.inf) + cost, jnp.inf))
        return new, jnp.any(new < f), n + 1

    field, _, _ = jax.lax.while_loop(
        lambda c: c[1] & (c[2] < cells * cells), relax, (field, jnp.bool_(True), 0)
    )
    return field


def lookup(field: jax.Array, world: World, goal: jax.Array, point: jax.Array) -> jax.Array:
    """() m, the geodesic distance at ``point`` (2,) to the field's ``goal`` (2,) (see
    the module docstring)."""
    cells = field.shape[0]
    d = _cell_size(world, cells)
    u = (point - world.bounds[0:2]) / d - 0.5  # (col, row) in cell units
    lo = jnp.floor(u).astype(jnp.int32)
    t = u - lo  # bilinear weights; past the outer centres both corners are the edge cell
    bilinear, fallback = 0.0, jnp.inf
    for dj, di in ((0, 0), (1, 0), (0, 1), (1, 1)):
        j = jnp.clip(lo[0] + dj, 0, cells - 1)
        i = jnp.clip(lo[1] + di, 0, cells - 1)
        w = (t[0] if dj else 1.0 - t[0]) * (t[1] if di else 1.0 - t[1])
        bilinear = bilinear + w * field[i, j]  # inf (or nan, 0 * inf) at a blocked corner
        centre = world.bounds[0:2] + (jnp.stack([j, i]).astype(jnp.float32) + 0.5) * d
        fallback = jnp.minimum(fallback, field[i, j] + norm(point - centre))
    best = jnp.where(jnp.isfinite(bilinear), bilinear, fallback)
    straight = norm(point - goal)
    return jnp.where(straight <= _SEED * d, jnp.minimum(best, straight), best)
