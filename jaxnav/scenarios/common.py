"""Building blocks shared by the scenario generators (pure functions of a key)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from jaxnav.sim.geometry import box_distance, norm, point_segment_distance
from jaxnav.sim.grid import grid_clearance
from jaxnav.sim.types import Agents, EnvParams, Pedestrians, World

NUM_CANDIDATES = 32  # candidates per placement; the first valid one is taken
# starts and goals in structured worlds: 32 left 47 of 100,000 turtlebot3-world resets
# without a fitting candidate; 128 make that about 1e-13
FREE_CANDIDATES = 128


@dataclasses.dataclass(frozen=True)
class ScenarioSpec:
    """Static (shape-fixing) facts a generator needs."""

    num_agents: int
    max_segments: int
    max_circles: int
    max_pedestrians: int
    max_boxes: int = 0
    grid_cells: tuple[int, int] = (0, 0)  # grid scenario: cells along x and y
    grid_blocks: int = 0  # grid scenario: filled cells
    cell_size: float = 1.0
    rooms: tuple[int, int] = (2, 2)  # rooms / corridor scenarios: rooms along x (and y)
    door_width: float = 0.9  # m
    corridor_width: float = 1.2  # m
    grid_primitive: str = "boxes"  # grid scenario: blocks as boxes or as 4 segments each
    starts: tuple = ()  # map scenario: fixed [x, y, heading] per agent
    goals: tuple = ()  # map scenario: fixed [x, y] per agent
    map_range: tuple[int, int] = (0, 0)  # map scenario: (first, count) of the grids; 0: all


def choose_distinct(key: jax.Array, n: int, k: int) -> jax.Array:
    """(k,) distinct indices of range(n) in uniformly random order: the first k steps of
    a Fisher-Yates shuffle (on CPU about a tenth of ``jax.random.permutation``'s sort)."""
    u = jax.random.uniform(key, (k,))

    def swap(perm, x):
        i, ui = x
        j = jnp.minimum(i + (ui * (n - i)).astype(jnp.int32), n - 1)
        pi, pj = perm[i], perm[j]
        return perm.at[i].set(pj).at[j].set(pi), None

    perm, _ = jax.lax.scan(swap, jnp.arange(n), (jnp.arange(k), u))
    return perm[:k]


def arena_walls(arena: jax.Array) -> jax.Array:
    """(4, 4) walls around [0, w] x [0, h]."""
    w, h = arena[0], arena[1]
    z = jnp.zeros(())
    return jnp.stack(
        [
            jnp.stack([z, z, w, z]),
            jnp.stack([w, z, w, h]),
            jnp.stack([w, h, z, h]),
            jnp.stack([z, h, z, z]),
        ]
    )


def bounds_of(arena: jax.Array) -> jax.Array:
    """(4,) xmin, ymin, xmax, ymax of the arena."""
    return jnp.array([0.0, 0.0, 0.0, 0.0]).at[2:].set(arena)


def draw_agent_limits(key: jax.Array, n: int, params: EnvParams) -> tuple[jax.Array, jax.Array]:
    """Per-agent radius (N,) and top speed (N,) drawn from the params' ranges."""
    k1, k2 = jax.random.split(key)
    radius = jax.random.uniform(
        k1, (n,), minval=params.robot.radius[0], maxval=params.robot.radius[1]
    )
    max_v = jax.random.uniform(k2, (n,), minval=params.robot.max_v[0], maxval=params.robot.max_v[1])
    return radius, max_v


def empty_pedestrians(m: int, k: int = 0) -> Pedestrians:
    return Pedestrians(
        pos=jnp.zeros((m, 2)),
        vel=jnp.zeros((m, 2)),
        radius=jnp.zeros((m,)),
        mask=jnp.zeros((m,), bool),
        waypoints=jnp.zeros((m, k, 2)),
        wp_index=jnp.zeros((m,), jnp.int32),
        speed=jnp.zeros((m,)),
    )


def clear_of_world(
    world: World, points: jax.Array, margin: jax.Array, grids: Any = None
) -> jax.Array:
    """(...,) True where a disc of radius ``margin`` (shaped like points[..., 0]) at
    ``points`` (..., 2) is inside the bounds and off every wall, pillar and box (and,
    with ``grids``, every blocked cell of the world's map, by a cell's lower bound on
    its clearance: conservative by up to a cell diagonal)."""
    b, m = world.bounds, margin[..., None]
    inside = jnp.all((points >= b[0:2] + m) & (points <= b[2:4] - m), -1)
    seg = world.segments
    d_seg = point_segment_distance(points[..., None, :], seg[:, :2], seg[:, 2:])  # (..., S)
    off_walls = jnp.all((d_seg > m) | ~world.segment_mask, axis=-1)
    c = world.circles
    d_circ = norm(points[..., None, :] - c[:, :2]) - c[:, 2]  # (..., C)
    off_pillars = jnp.all((d_circ > m) | ~world.circle_mask, axis=-1)
    d_box = box_distance(points[..., None, :], world.boxes)  # (..., K)
    off_boxes = jnp.all((d_box > m) | ~world.box_mask, axis=-1)
    ok = inside & off_walls & off_pillars & off_boxes
    if grids is not None:  # a lower bound from one lookup: conservative, and cheap
        d_grid = grid_clearance(grids, jnp.maximum(world.grid, 0), points)
        ok = ok & ((d_grid > margin) | (world.grid < 0))
    return ok


def spawn_pedestrians(
    key: jax.Array, m: int, params: EnvParams, world: World, agents: Agents, k: int = 0
) -> Pedestrians:
    """Up to ``m`` discs (count drawn from ``params.scenario.num_pedestrians``), placed in the free
    space of ``world`` clear of every agent's start and goal, moving in a random direction
    at a speed drawn from ``params.scenario.pedestrian_speed``; with ``k > 0`` each also gets a loop
    of ``k`` waypoints drawn uniformly in the arena."""
    bounds = world.bounds
    k_n, k_r, k_v, k_dir, k_pos, k_wp = jax.random.split(key, 6)
    count = jax.random.randint(
        k_n, (), params.scenario.num_pedestrians[0], params.scenario.num_pedestrians[1] + 1
    )
    radius = jax.random.uniform(
        k_r,
        (m,),
        minval=params.scenario.pedestrian_radius[0],
        maxval=params.scenario.pedestrian_radius[1],
    )
    speed = jax.random.uniform(
        k_v,
        (m,),
        minval=params.scenario.pedestrian_speed[0],
        maxval=params.scenario.pedestrian_speed[1],
    )
    ang = jax.random.uniform(k_dir, (m,), minval=-jnp.pi, maxval=jnp.pi)
    lo, hi = bounds[0:2], bounds[2:4]
    cand = jax.random.uniform(
        k_pos,
        (m, NUM_CANDIDATES, 2),
        minval=lo + radius[:, None, None],
        maxval=hi - radius[:, None, None],
    )
    points = jnp.concatenate([agents.pos, agents.goal])  # (2N, 2)
    point_r = jnp.concatenate([agents.radius, agents.radius])
    gap = norm(cand[:, :, None] - points[None, None]) - radius[:, None, None] - point_r
    fits = clear_of_world(
        world, cand, jnp.broadcast_to(radius[:, None], cand.shape[:2]), params.grids
    )
    ok = jnp.all(gap > params.scenario.clearance, axis=-1) & fits  # (M, K)
    pick = jnp.argmax(ok, axis=-1)  # the first clear candidate (else the first one)
    pos = jnp.take_along_axis(cand, pick[:, None, None], axis=1)[:, 0]
    vel = speed[:, None] * jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)
    wps = jax.random.uniform(
        k_wp, (m, k, 2), minval=lo + radius[:, None, None], maxval=hi - radius[:, None, None]
    )
    return Pedestrians(
        pos=pos,
        vel=vel,
        radius=radius,
        mask=jnp.arange(m) < count,
        waypoints=wps,
        wp_index=jnp.zeros((m,), jnp.int32),
        speed=speed,
    )


def make_agents(
    pos: jax.Array,
    theta: jax.Array,
    goal: jax.Array,
    radius: jax.Array,
    max_v: jax.Array,
    present: jax.Array | None = None,
) -> Agents:
    """Agents at rest at their starts; ``present`` (N,) bool (default all) marks the
    slots that hold a robot (absent ones start done)."""
    n = pos.shape[0]
    present = jnp.ones((n,), bool) if present is None else present
    return Agents(
        pos=pos.astype(jnp.float32),
        theta=theta.astype(jnp.float32),
        vel=jnp.zeros((n, 2)),
        radius=radius.astype(jnp.float32),
        max_v=max_v.astype(jnp.float32),
        goal=goal.astype(jnp.float32),
        done=~present,
        success=jnp.zeros((n,), bool),
        collision=jnp.zeros((n,), jnp.int32),
        lidar_offset=jnp.zeros((n,)),
        range_scale=jnp.ones((n,)),
        present=present,
    )


def heading_to(start: jax.Array, goal: jax.Array) -> jax.Array:
    d = goal - start
    return jnp.arctan2(d[..., 1], d[..., 0])


def _closest_approach(s_a, g_a, v_a, s_b, g_b, v_b) -> jax.Array:
    """Minimum distance between two agents moving straight to their goals at speeds
    v_a, v_b from time 0 (each stops at its goal), sampled on a time grid."""
    ta = norm(g_a - s_a) / v_a
    tb = norm(g_b - s_b) / v_b
    t = jnp.linspace(0.0, 1.0, 33) * jnp.maximum(ta, tb)
    pa = s_a + jnp.clip(t / jnp.maximum(ta, 1e-6), 0, 1)[:, None] * (g_a - s_a)
    pb = s_b + jnp.clip(t / jnp.maximum(tb, 1e-6), 0, 1)[:, None] * (g_b - s_b)
    return jnp.min(norm(pa - pb))


def place_agents(
    key: jax.Array,
    radius: jax.Array,
    max_v: jax.Array,
    lo: jax.Array,
    hi: jax.Array,
    min_goal_distance: jax.Array,
    clearance: jax.Array,
    interact: bool = False,
) -> tuple[jax.Array, jax.Array]:
    """Starts and goals (N, 2) drawn in the box [lo, hi] (shrunk by each radius).

    Agent i takes the first of NUM_CANDIDATES (start, goal) pairs whose start and goal
    keep ``r_i + r_j + clearance`` from the earlier agents' starts and goals and whose
    goal is at least ``min_goal_distance`` away; with ``interact`` its straight path
    must also come within ``r_i + r_j + clearance`` of an earlier agent's path (CADRL
    random interacting cases). If no candidate satisfies everything, the one that
    violates least (most spacing) is used.
    """
    n = radius.shape[0]
    keys = jax.random.split(key, n)

    def place(i, carry):
        starts, goals = carry
        k1, k2 = jax.random.split(keys[i])
        m = radius[i] + clearance
        cand_s = jax.random.uniform(k1, (NUM_CANDIDATES, 2), minval=lo + m, maxval=hi - m)
        cand_g = jax.random.uniform(k2, (NUM_CANDIDATES, 2), minval=lo + m, maxval=hi - m)
        earlier = jnp.arange(n) < i
        need = radius[i] + radius + clearance  # (N,)
        ds = norm(cand_s[:, None] - starts[None]) - need  # (K, N)
        dg = norm(cand_g[:, None] - goals[None]) - need
        spacing = jnp.min(jnp.where(earlier[None], jnp.minimum(ds, dg), jnp.inf), axis=-1)
        far = norm(cand_g - cand_s) >= min_goal_distance
        ok = (spacing >= 0) & far
        if interact:
            cpa = jax.vmap(
                lambda s, g: jax.vmap(
                    lambda sb, gb, vb: _closest_approach(s, g, max_v[i], sb, gb, vb)
                )(starts, goals, max_v)
            )(cand_s, cand_g)  # (K, N)
            meets = jnp.any((cpa < need[None]) & earlier[None], axis=-1) | (i == 0)
            ok = ok & meets
        score = jnp.minimum(spacing, 1e3) + far * 1e3  # fallback: least violation
        j = jnp.argmax(jnp.where(ok, 1e9 - jnp.arange(NUM_CANDIDATES), score))
        return starts.at[i].set(cand_s[j]), goals.at[i].set(cand_g[j])

    init = (jnp.full((n, 2), 1e6), jnp.full((n, 2), -1e6))  # far away: never in conflict
    return jax.lax.fori_loop(0, n, place, init)


def place_in_free_space(
    key: jax.Array,
    radius: jax.Array,
    lo: jax.Array,
    hi: jax.Array,
    min_goal_distance: jax.Array,
    clearance: jax.Array,
    free: Callable[[jax.Array, jax.Array], jax.Array],
    draw: Callable[[jax.Array, int, jax.Array], jax.Array] | None = None,
) -> tuple[jax.Array, jax.Array]:
    """Starts and goals (N, 2) in a structured world's free space, inside [lo, hi].

    ``draw(key, k, margin) -> (k, 2)`` proposes candidates (default: uniform in [lo, hi]
    shrunk by the margin), e.g. only where a map's free space is.

    ``free(points (K, 2), margin (K,)) -> (K,)`` says where a disc of radius margin fits
    (e.g. :func:`clear_of_world`). Agent i takes the first of FREE_CANDIDATES starts that
    fits with ``r_i + clearance`` and keeps ``r_i + r_j + clearance`` from the earlier
    agents' starts, then the first goal that does the same (against earlier goals) at
    least ``min_goal_distance`` from its start. Start and goal are drawn apart (not as
    pairs, as :func:`place_agents` does) because in cramped worlds a fitting pair is rare.
    Where no candidate qualifies, the least violation is used (fit first, then distance).
    """
    n = radius.shape[0]
    keys = jax.random.split(key, n)
    first = 1e9 - jnp.arange(FREE_CANDIDATES, dtype=jnp.float32) * 1e3  # earliest wins

    def propose(k, count, m):
        if draw is not None:
            return draw(k, count, m)
        return jax.random.uniform(k, (count, 2), minval=lo + m, maxval=hi - m)

    def place(i, carry):
        starts, goals = carry
        k1, k2 = jax.random.split(keys[i])
        m = radius[i] + clearance
        margins = jnp.full((FREE_CANDIDATES,), m)
        earlier = (jnp.arange(n) < i)[None]
        need = (radius[i] + radius + clearance)[None]  # (1, N)

        def spacing(cand, taken):  # (K,) least gap to earlier agents' points
            gap = norm(cand[:, None] - taken[None]) - need
            return jnp.minimum(jnp.min(jnp.where(earlier, gap, jnp.inf), axis=-1), 1e3)

        cand_s = propose(k1, FREE_CANDIDATES, m)
        fit_s, gap_s = free(cand_s, margins), spacing(cand_s, starts)
        js = jnp.argmax(jnp.where(fit_s & (gap_s >= 0), first, fit_s * 1e4 + gap_s))
        cand_g = propose(k2, FREE_CANDIDATES, m)
        fit_g, gap_g = free(cand_g, margins), spacing(cand_g, goals)
        far = norm(cand_g - cand_s[js]) >= min_goal_distance
        jg = jnp.argmax(
            jnp.where(fit_g & far & (gap_g >= 0), first, fit_g * 1e4 + far * 1e3 + gap_g)
        )
        return starts.at[i].set(cand_s[js]), goals.at[i].set(cand_g[jg])

    init = (jnp.full((n, 2), 1e6), jnp.full((n, 2), -1e6))  # far away: never in conflict
    return jax.lax.fori_loop(0, n, place, init)


def keep_clear(
    dist_to_points: jax.Array, size: jax.Array, radius: jax.Array, clearance: jax.Array
) -> jax.Array:
    """(K,) True where an obstacle keeps clear of every start and goal.

    dist_to_points: (K, P) distance from each obstacle to each start/goal point (its
    surface, for walls; its centre, for pillars: then ``size`` (K,) is its radius).
    radius: (P,) the radius of the agent at each point.
    """
    return jnp.all(dist_to_points > size[:, None] + radius[None, :] + clearance, axis=-1)


def world_of(
    segments: jax.Array,
    seg_mask: jax.Array,
    circles: jax.Array,
    circ_mask: jax.Array,
    arena: jax.Array,
    boxes: jax.Array | None = None,
    box_mask: jax.Array | None = None,
) -> World:
    if boxes is None:
        boxes, box_mask = jnp.zeros((0, 4)), jnp.zeros((0,), bool)
    return World(
        segments=segments.astype(jnp.float32),
        segment_mask=seg_mask,
        circles=circles.astype(jnp.float32),
        circle_mask=circ_mask,
        bounds=bounds_of(arena).astype(jnp.float32),
        boxes=boxes.astype(jnp.float32),
        box_mask=box_mask,
    )
