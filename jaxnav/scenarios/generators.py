"""Procedural scenario generators: ``key, params, spec -> (World, Agents, Pedestrians)``.

* ``random-obstacles``: a walled arena with a random number of pillars and inner
  walls; starts and goals keep ``clearance`` from every obstacle and from each other.
* ``circle-swap``: agents evenly on a ring of radius ``swap_radius``, each heading for
  the antipodal point (the classic ORCA/CADRL stress test); the ring's phase is random.
  With fewer robots present than slots (``env.agents_range``) the ring is theirs.

The sequential placements (``random-obstacles``, ``crossings``, ``grid``) place slot i
against the earlier slots only, so their first ``num_present`` slots are a valid world
of that many robots as they stand.
* ``crossings``: CADRL-style random interacting cases: starts and goals resampled until
  each agent's straight path meets an earlier agent's path.
* ``grid``: a walled room of square cells, ``grid_fill`` of them solid blocks (solid
  boxes, or each block's 4 edges as wall segments with ``grid_primitive=segments``),
  starts and goals at the centres of distinct free
  cells, as in JaxMARL's JaxNav ``Grid-Rand`` maps (reachability is not enforced).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.config import ConfigError, EnvConfig
from jaxnav.scenarios.common import (
    ScenarioSpec,
    arena_walls,
    choose_distinct,
    draw_agent_limits,
    empty_pedestrians,
    heading_to,
    keep_clear,
    make_agents,
    place_agents,
    world_of,
)
from jaxnav.scenarios.registry import register
from jaxnav.sim.geometry import box_edges, norm, point_segment_distance
from jaxnav.sim.types import EnvParams


def _padded_walls(inner: jax.Array, inner_mask: jax.Array, arena: jax.Array, spec: ScenarioSpec):
    """The 4 arena walls followed by the inner walls, padded to spec.max_segments."""
    segs = jnp.concatenate([arena_walls(arena), inner], axis=0)
    mask = jnp.concatenate([jnp.ones((4,), bool), inner_mask], axis=0)
    return segs[: spec.max_segments], mask[: spec.max_segments]


def random_obstacles(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
    n, c = spec.num_agents, spec.max_circles
    n_inner = max(spec.max_segments - 4, 0)
    keys = jax.random.split(key, 8)
    radius, max_v = draw_agent_limits(keys[0], n, params)
    lo, hi = jnp.zeros(2), params.scenario.arena
    starts, goals = place_agents(
        keys[1], radius, max_v, lo, hi, params.scenario.min_goal_distance, params.scenario.clearance
    )
    theta = jax.random.uniform(keys[2], (n,), minval=-jnp.pi, maxval=jnp.pi)
    points = jnp.concatenate([starts, goals])  # (2N, 2)
    point_r = jnp.concatenate([radius, radius])

    # Pillars: a random count, each kept only if it leaves every start and goal clear.
    cr = jax.random.uniform(
        keys[3],
        (c,),
        minval=params.scenario.circle_radius[0],
        maxval=params.scenario.circle_radius[1],
    )
    cc = jax.random.uniform(keys[4], (c, 2), minval=lo, maxval=hi)
    n_circ = jax.random.randint(
        keys[5], (), params.scenario.num_circles[0], params.scenario.num_circles[1] + 1
    )
    dcirc = norm(cc[:, None] - points[None])
    circ_mask = (jnp.arange(c) < n_circ) & keep_clear(dcirc, cr, point_r, params.scenario.clearance)
    circles = jnp.concatenate([cc, cr[:, None]], axis=-1)

    # Inner walls: random centre, orientation and length, kept if clear likewise.
    kw = jax.random.split(keys[6], 4)
    mid = jax.random.uniform(kw[0], (n_inner, 2), minval=lo, maxval=hi)
    ang = jax.random.uniform(kw[1], (n_inner,), minval=0.0, maxval=jnp.pi)
    length = jax.random.uniform(
        kw[2],
        (n_inner,),
        minval=params.scenario.wall_length[0],
        maxval=params.scenario.wall_length[1],
    )
    half = 0.5 * length[:, None] * jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)
    a, b = jnp.clip(mid - half, lo, hi), jnp.clip(mid + half, lo, hi)  # inside the arena
    n_walls = jax.random.randint(
        kw[3], (), params.scenario.num_walls[0], params.scenario.num_walls[1] + 1
    )
    dwall = point_segment_distance(points[None], a[:, None], b[:, None])  # (W, 2N)
    wall_mask = (jnp.arange(n_inner) < n_walls) & keep_clear(
        dwall, jnp.zeros(n_inner), point_r, params.scenario.clearance
    )
    segs, seg_mask = _padded_walls(
        jnp.concatenate([a, b], -1), wall_mask, params.scenario.arena, spec
    )
    world = world_of(segs, seg_mask, circles, circ_mask, params.scenario.arena)
    return (
        world,
        make_agents(starts, theta, goals, radius, max_v),
        empty_pedestrians(spec.max_pedestrians),
    )


def _open_arena(params: EnvParams, spec: ScenarioSpec):
    segs, seg_mask = _padded_walls(
        jnp.zeros((max(spec.max_segments - 4, 0), 4)),
        jnp.zeros((max(spec.max_segments - 4, 0),), bool),
        params.scenario.arena,
        spec,
    )
    c = spec.max_circles
    return world_of(segs, seg_mask, jnp.zeros((c, 3)), jnp.zeros((c,), bool), params.scenario.arena)


def circle_swap(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
    n = spec.num_agents
    k1, k2 = jax.random.split(key)
    radius, max_v = draw_agent_limits(k1, n, params)
    phase = jax.random.uniform(k2, (), minval=0.0, maxval=2 * jnp.pi)
    # a ring of the robots present (env.agents_range); absent slots fall where they may
    ang = phase + 2 * jnp.pi * jnp.arange(n) / params.scenario.num_present
    ring = jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1) * params.scenario.swap_radius
    centre = params.scenario.arena / 2
    starts, goals = centre + ring, centre - ring
    agents = make_agents(starts, heading_to(starts, goals), goals, radius, max_v)
    return _open_arena(params, spec), agents, empty_pedestrians(spec.max_pedestrians)


def crossings(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
    n = spec.num_agents
    k1, k2 = jax.random.split(key)
    radius, max_v = draw_agent_limits(k1, n, params)
    starts, goals = place_agents(
        k2,
        radius,
        max_v,
        jnp.zeros(2),
        params.scenario.arena,
        params.scenario.min_goal_distance,
        params.scenario.clearance,
        interact=True,
    )
    agents = make_agents(starts, heading_to(starts, goals), goals, radius, max_v)
    return _open_arena(params, spec), agents, empty_pedestrians(spec.max_pedestrians)


def grid(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
    n = spec.num_agents
    nx, ny = spec.grid_cells
    k_cells, k_lim, k_jit = jax.random.split(key, 3)
    radius, max_v = draw_agent_limits(k_lim, n, params)
    order = choose_distinct(k_cells, nx * ny, spec.grid_blocks + 2 * n)
    blocks, free = order[: spec.grid_blocks], order[spec.grid_blocks :]
    c = spec.cell_size
    lo = jnp.stack([blocks % nx, blocks // nx], -1).astype(jnp.float32) * c  # (K, 2)
    cells = jnp.concatenate([lo, lo + c], -1)  # (K, 4) xmin, ymin, xmax, ymax
    world = _open_arena(params, spec)
    if spec.grid_primitive == "boxes":
        pad = spec.max_boxes - cells.shape[0]
        world = world.replace(
            boxes=jnp.concatenate([cells, jnp.zeros((pad, 4))]),
            box_mask=jnp.arange(spec.max_boxes) < cells.shape[0],
        )
    else:
        edges = box_edges(cells).reshape(-1, 4)
        pad = spec.max_segments - 4 - edges.shape[0]
        inner = jnp.concatenate([edges, jnp.zeros((pad, 4))])
        inner_mask = jnp.arange(inner.shape[0]) < edges.shape[0]
        segs, seg_mask = _padded_walls(inner, inner_mask, params.scenario.arena, spec)
        world = world.replace(segments=segs, segment_mask=seg_mask)
    centres = (jnp.stack([free % nx, free // nx], -1).astype(jnp.float32) + 0.5) * c
    starts, goals = centres[:n], centres[n:]
    theta = jax.random.uniform(k_jit, (n,), minval=-jnp.pi, maxval=jnp.pi)
    agents = make_agents(starts, theta, goals, radius, max_v)
    return world, agents, empty_pedestrians(spec.max_pedestrians)


def _check_grid(cfg: EnvConfig, spec: ScenarioSpec) -> None:
    blocks, (nx, ny) = spec.grid_blocks, spec.grid_cells
    if spec.grid_primitive == "boxes" and spec.max_boxes < blocks:
        raise ConfigError("env.scenario.max_boxes", f"grid with {blocks} blocks needs >= {blocks}")
    if spec.grid_primitive == "segments" and spec.max_segments < 4 + 4 * blocks:
        raise ConfigError(
            "env.scenario.max_segments",
            f"grid with {blocks} blocks as segments needs >= {4 + 4 * blocks}",
        )
    if blocks + 2 * spec.num_agents > nx * ny:
        raise ConfigError("env.scenario.grid_fill", "leaves too few free cells")


register(
    "random-obstacles",
    random_obstacles,
    example=("env.num_agents=2", "env.scenario.num_circles=[4,8]", "env.scenario.num_walls=[2,4]"),
)
register(
    "circle-swap",
    circle_swap,
    example=(
        "env.num_agents=6",
        "env.dynamics=cadrl",
        "env.scenario.arena=[10,10]",
        "env.scenario.swap_radius=4",
    ),
)
register(
    "crossings",
    crossings,
    example=("env.num_agents=4", "env.dynamics=cadrl", "env.scenario.arena=[10,10]"),
)
register(
    "grid",
    grid,
    _check_grid,
    example=(
        "env.num_agents=4",
        "env.dynamics=holonomic",
        "env.scenario.arena=[11,11]",
        "env.scenario.max_boxes=40",
    ),
)
