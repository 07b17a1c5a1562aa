"""Structured worlds: rooms, corridors, a TurtleBot3-world-like arena, a staged ladder.

The geometry of each world is drawn first (walls as segments, furniture and pillars as
circles, scaled to ``params.scenario.arena``); starts and goals are then drawn in its free space
(:func:`jaxnav.scenarios.common.place_in_free_space`). Every layout keeps its
free space connected, so every goal is reachable (checked by a flood fill in the tests).

* ``rooms``: ``rooms = (nx, ny)`` rooms on a grid; every wall between two neighbouring
  rooms has a doorway of ``door_width`` at a random place along it.
* ``corridor``: a corridor of ``corridor_width`` along x through the middle, ``rooms[0]``
  rooms on each side, each with a doorway onto the corridor at a random place.
* ``turtlebot3-world``: a hexagonal wall (circumradius half the arena's shorter side)
  around a 3 x 3 grid of pillars, after the ROBOTIS ``turtlebot3_world`` map.
* ``stage1`` .. ``stage5``: a ladder after the TurtleBot3 DRL curricula: 1 an empty walled
  arena, 2 four static pillars, 3 two baffle walls, 4 moving obstacles (the scenario's
  pedestrians, which must be configured), 5 a house: four rooms joined by doorways, with
  furniture.

Each layout registers the padded sizes it needs (its capacity check) with its generator.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.config import ConfigError, EnvConfig
from jaxnav.scenarios.common import (
    ScenarioSpec,
    arena_walls,
    clear_of_world,
    draw_agent_limits,
    empty_pedestrians,
    make_agents,
    place_in_free_space,
    world_of,
)
from jaxnav.scenarios.registry import needs, register
from jaxnav.sim.types import EnvParams

DOOR_MARGIN = 0.1  # m of wall kept at each end of a wall that has a doorway


def _pad(x: jax.Array, n: int, width: int) -> tuple[jax.Array, jax.Array]:
    """Rows of x zero-padded to n, and the (n,) mask of real rows."""
    k = x.shape[0]
    return jnp.concatenate([x, jnp.zeros((n - k, width))]), jnp.arange(n) < k


def _populate(
    key: jax.Array,
    params: EnvParams,
    spec: ScenarioSpec,
    segments: jax.Array,
    circles: jax.Array,
    inside: jax.Array | None = None,
):
    """World, agents placed in its free space, and no pedestrians.

    segments (S, 4) and circles (C, 3) are all the world's walls and pillars (S and C
    within the spec's padded sizes); ``inside`` (V, 2), counter-clockwise vertices of a
    convex polygon that starts and goals must also lie in.
    """
    segs, seg_mask = _pad(segments, spec.max_segments, 4)
    circ, circ_mask = _pad(circles.reshape(-1, 3), spec.max_circles, 3)
    world = world_of(segs, seg_mask, circ, circ_mask, params.scenario.arena)

    def free(points: jax.Array, margin: jax.Array) -> jax.Array:
        ok = clear_of_world(world, points, margin)
        if inside is not None:
            ok = ok & inside_convex(inside, points, margin)
        return ok

    k_lim, k_place, k_theta = jax.random.split(key, 3)
    n = spec.num_agents
    radius, max_v = draw_agent_limits(k_lim, n, params)
    lo, hi = jnp.zeros(2), params.scenario.arena
    starts, goals = place_in_free_space(
        k_place, radius, lo, hi, params.scenario.min_goal_distance, params.scenario.clearance, free
    )
    theta = jax.random.uniform(k_theta, (n,), minval=-jnp.pi, maxval=jnp.pi)
    agents = make_agents(starts, theta, goals, radius, max_v)
    return world, agents, empty_pedestrians(spec.max_pedestrians)


def inside_convex(vertices: jax.Array, points: jax.Array, margin: jax.Array) -> jax.Array:
    """(K,) True where a disc of radius margin (K,) at points (K, 2) lies inside the convex
    polygon with counter-clockwise vertices (V, 2)."""
    a, b = vertices, jnp.roll(vertices, -1, axis=0)
    edge = b - a
    length = jnp.linalg.norm(edge, axis=-1)
    rel = points[:, None, :] - a[None]  # (K, V, 2)
    # signed distance to the left of each edge (inside for a counter-clockwise polygon)
    side = (edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]) / length
    return jnp.all(side > margin[:, None], axis=-1)


def _doorway(length: jax.Array, door: float, u: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(start, width) along a wall of ``length`` of a doorway of width ``door`` placed at
    u in [0, 1] of the room left beside DOOR_MARGIN at both ends (broadcasts over u)."""
    door = jnp.minimum(door, 0.8 * length)  # a short wall keeps some wall either side
    margin = jnp.minimum(DOOR_MARGIN, 0.1 * length)
    return margin + u * jnp.maximum(length - door - 2 * margin, 0.0), door


def _wall_with_door(p0: jax.Array, p1: jax.Array, u: jax.Array, door: float) -> jax.Array:
    """(2, 4): the wall p0-p1 with a doorway (see :func:`_doorway`)."""
    length = jnp.linalg.norm(p1 - p0)
    d = (p1 - p0) / length
    lo, door = _doorway(length, door, u)
    a, b = p0 + lo * d, p0 + (lo + door) * d
    return jnp.stack([jnp.concatenate([p0, a]), jnp.concatenate([b, p1])])


def rooms(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
    nx, ny = spec.rooms
    w, h = params.scenario.arena[0], params.scenario.arena[1]
    cw, ch = w / nx, h / ny
    walls = []  # (p0, p1) of every wall between two neighbouring rooms
    for i in range(1, nx):
        for j in range(ny):
            walls.append(((i * cw, j * ch), (i * cw, (j + 1) * ch)))
    for j in range(1, ny):
        for i in range(nx):
            walls.append(((i * cw, j * ch), ((i + 1) * cw, j * ch)))
    k_door, k_rest = jax.random.split(key)
    segs = [arena_walls(params.scenario.arena)]
    if walls:
        u = jax.random.uniform(k_door, (len(walls),))
        for (p0, p1), ui in zip(walls, u):
            segs.append(_wall_with_door(jnp.stack(p0), jnp.stack(p1), ui, spec.door_width))
    return _populate(k_rest, params, spec, jnp.concatenate(segs), jnp.zeros((0, 3)))


def corridor(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
    k = spec.rooms[0]
    w, h = params.scenario.arena[0], params.scenario.arena[1]
    half = 0.5 * jnp.minimum(spec.corridor_width, 0.8 * h)
    y_lo, y_hi = h / 2 - half, h / 2 + half
    rw = w / k
    k_door, k_rest = jax.random.split(key)
    u = jax.random.uniform(k_door, (2, k))
    segs = [arena_walls(params.scenario.arena)]
    offset, door = _doorway(rw, spec.door_width, u)  # (2, k): each room's doorway
    for side, y in enumerate((y_lo, y_hi)):
        # the corridor wall on this side, open where each room's doorway is
        lo = jnp.arange(k) * rw + offset[side]
        starts = jnp.concatenate([jnp.zeros(1), lo + door])
        ends = jnp.concatenate([lo, jnp.full((1,), w)])
        yy = jnp.full((k + 1,), y)
        segs.append(jnp.stack([starts, yy, ends, yy], -1))
        # dividers between neighbouring rooms, from the corridor to the outer wall
        far = 0.0 if side == 0 else h
        x = jnp.arange(1, k) * rw
        segs.append(jnp.stack([x, jnp.full_like(x, y), x, jnp.full_like(x, far)], -1))
    return _populate(k_rest, params, spec, jnp.concatenate(segs), jnp.zeros((0, 3)))


def hexagon(centre: jax.Array, circumradius: jax.Array) -> jax.Array:
    """(6, 2) counter-clockwise vertices of a hexagon with flat top and bottom."""
    ang = jnp.arange(6) * (jnp.pi / 3)
    return centre + circumradius * jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)


def turtlebot3_world(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
    centre = params.scenario.arena / 2
    r = 0.5 * jnp.min(params.scenario.arena)
    v = hexagon(centre, r)
    segs = jnp.concatenate([v, jnp.roll(v, -1, axis=0)], axis=-1)
    # 3 x 3 pillars; in the ROBOTIS map 1.1 m apart, radius 0.15 m, hexagon ~2.3 m
    g = jnp.array([-1.0, 0.0, 1.0]) * 0.48 * r
    gx, gy = jnp.meshgrid(g, g)
    pillars = jnp.stack(
        [centre[0] + gx.ravel(), centre[1] + gy.ravel(), jnp.full((9,), 0.065 * r)], -1
    )
    return _populate(key, params, spec, segs, pillars, inside=v)


def _stage_pillars(params: EnvParams) -> jax.Array:
    """(4, 3) the four static pillars of stage 2: at a quarter of the arena from its
    centre along both axes."""
    c, q = params.scenario.arena / 2, params.scenario.arena / 4
    sx, sy = jnp.array([-1.0, 1.0, -1.0, 1.0]), jnp.array([-1.0, -1.0, 1.0, 1.0])
    r = jnp.full((4,), 0.04 * jnp.min(params.scenario.arena))
    return jnp.stack([c[0] + sx * q[0], c[1] + sy * q[1], r], -1)


def _stage_baffles(params: EnvParams) -> jax.Array:
    """(2, 4): stage 3's walls, one from each side wall, leaving an S-shaped passage."""
    w, h = params.scenario.arena[0], params.scenario.arena[1]
    return jnp.stack(
        [jnp.stack([0.0 * w, h / 3, 0.6 * w, h / 3]), jnp.stack([w, 2 * h / 3, 0.4 * w, 2 * h / 3])]
    )


def _house(params: EnvParams, door: float) -> tuple[jax.Array, jax.Array]:
    """Walls (7, 4) and furniture (3, 3) of stage 5's four-room house."""
    w, h = params.scenario.arena[0], params.scenario.arena[1]
    p = lambda x, y: jnp.stack([x * w, y * h])
    # a hall wall across at 55% height with two doorways, one wall down each half
    cross = _wall_with_door(p(0.0, 0.55), p(0.5, 0.55), jnp.array(0.2), door)
    cross2 = _wall_with_door(p(0.5, 0.55), p(1.0, 0.55), jnp.array(0.5), door)
    lower = _wall_with_door(p(0.5, 0.0), p(0.5, 0.55), jnp.array(0.4), door)
    upper = _wall_with_door(p(0.35, 0.55), p(0.35, 1.0), jnp.array(0.5), door)
    # the two halves of the hall wall meet at x = 0.5: merge the shared end into one wall
    walls = jnp.concatenate(
        [cross[:1], jnp.concatenate([cross[1, :2], cross2[0, 2:]])[None], cross2[1:], lower, upper]
    )
    s = jnp.min(params.scenario.arena)
    furniture = jnp.stack(
        [
            jnp.stack([0.72 * w, 0.8 * h, 0.06 * s]),  # table in the living room
            jnp.stack([0.15 * w, 0.8 * h, 0.04 * s]),
            jnp.stack([0.8 * w, 0.25 * h, 0.05 * s]),
        ]
    )
    return walls, furniture


def stage(n: int):
    """The generator of ladder stage n (1..5)."""

    def generate(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
        segs, circles = arena_walls(params.scenario.arena), jnp.zeros((0, 3))
        if n == 2:
            circles = _stage_pillars(params)
        elif n == 3:
            segs = jnp.concatenate([segs, _stage_baffles(params)])
        elif n == 5:
            walls, circles = _house(params, spec.door_width)
            segs = jnp.concatenate([segs, walls])
        return _populate(key, params, spec, segs, circles)

    generate.__name__ = f"stage{n}"
    return generate


def _check_stage4(cfg: EnvConfig, spec: ScenarioSpec) -> None:
    needs(4)(cfg, spec)
    if cfg.scenario.num_pedestrians[0] < 1:
        raise ConfigError(
            "env.scenario.num_pedestrians",
            "stage4 has moving obstacles: set e.g. max_pedestrians=4 num_pedestrians=[4,4]",
        )


_ROOM_WALLS = lambda s: 4 + 2 * ((s.rooms[0] - 1) * s.rooms[1] + s.rooms[0] * (s.rooms[1] - 1))
_ROOMY = "env.scenario.max_segments=20"
register(
    "rooms",
    rooms,
    needs(_ROOM_WALLS),
    (_ROOMY, "env.num_agents=3", "env.scenario.arena=[6,6]", "env.scenario.rooms=[3,2]"),
)
register(
    "corridor",
    corridor,
    needs(lambda s: 4 + 4 * s.rooms[0]),
    (_ROOMY, "env.num_agents=3", "env.scenario.arena=[6,5]", "env.scenario.rooms=[3,1]"),
)
register(
    "turtlebot3-world",
    turtlebot3_world,
    needs(6, 9),
    (_ROOMY, "env.num_agents=2", "env.scenario.max_circles=9"),
)
register("stage1", stage(1), needs(4), (_ROOMY,))
register("stage2", stage(2), needs(4, 4), (_ROOMY,))
register("stage3", stage(3), needs(6), (_ROOMY,))
register(
    "stage4",
    stage(4),
    _check_stage4,
    (_ROOMY, "env.scenario.max_pedestrians=3", "env.scenario.num_pedestrians=[3,3]"),
)
register(
    "stage5",
    stage(5),
    needs(11, 3),
    ("env.num_agents=2", "env.scenario.arena=[8,6]", "env.scenario.max_segments=11"),
)
STRUCTURED = ("rooms", "corridor", "turtlebot3-world", *(f"stage{n}" for n in range(1, 6)))

__all__ = ["STRUCTURED", "hexagon", "inside_convex"]
