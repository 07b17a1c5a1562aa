"""The ``map`` scenario: a ROS occupancy-grid map (``env.scenario.map``, or one of
``env.scenario.maps`` per world) as the world.

The maps are read once (:mod:`jaxnav.scenarios.map_file`) into a
:class:`jaxnav.sim.grid.GridMaps` that ``EnvParams.grids`` carries for every world; a
world holds its map's index, its bounds (the map's extent, in the map's own frame: ROS
``map`` coordinates) and the 4 walls around them. Starts and goals are drawn among the
cells where the largest robot disc plus clearance fits, in the largest connected region
of them, so every goal can be reached from every start (or are fixed by
``env.scenario.starts`` / ``goals``).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.config import CONFIG_DIR, ConfigError, EnvConfig
from jaxnav.scenarios.common import (
    ScenarioSpec,
    arena_walls,
    clear_of_world,
    draw_agent_limits,
    empty_pedestrians,
    make_agents,
    place_in_free_space,
)
from jaxnav.scenarios.map_file import MapFileError, OccupancyMap, load_map
from jaxnav.scenarios.registry import register
from jaxnav.sim.grid import GridMaps, build_grids
from jaxnav.sim.types import EnvParams, World

# grid_nearest is exact up to at least this distance (m): clearance metrics below it
CLEARANCE_EXACT = 0.5


def resolve_map(path: str) -> str:
    """``path`` if it exists, else the shipped map of that relative path
    (``maps/office.yaml`` is ``jaxnav/configs/maps/office.yaml``)."""
    if Path(path).is_file():
        return path
    shipped = CONFIG_DIR / path
    if shipped.is_file():
        return str(shipped)
    maps = ", ".join(f"maps/{f.name}" for f in sorted((CONFIG_DIR / "maps").glob("*.yaml")))
    raise MapFileError(path, "file", f"not found; give a map.yaml (shipped: {maps})")


def map_paths(cfg: EnvConfig) -> list[str]:
    """The map files of ``cfg`` (``scenario.map`` or ``scenario.maps``), resolved."""
    sc = cfg.scenario
    return [resolve_map(p) for p in ([sc.map] if sc.map else sc.maps)]


def load_maps(cfg: EnvConfig, robot_radius: float, max_step: float) -> GridMaps:
    """The run's maps as :class:`GridMaps`.

    Args:
        cfg: the env config (``scenario.map``/``maps``, ``map_unknown``, ``clearance``).
        robot_radius: m, the largest robot radius.
        max_step: m, the farthest a robot moves in one step.
    """
    paths = map_paths(cfg)
    unknown = [cfg.scenario.map_unknown] * len(paths)
    return load_map_grids(paths, unknown, cfg.scenario.clearance, robot_radius, max_step)


def load_map_grids(
    paths: list[str], unknown: list[str], clearance: float, robot_radius: float, max_step: float
) -> GridMaps:
    """Map files (resolved ``paths``, each with its ``map_unknown``) as one
    :class:`GridMaps`; ``clearance`` m beyond ``robot_radius`` m keeps starts and goals
    off blocked cells, ``max_step`` m is the farthest a robot moves in one step."""
    maps = []
    for path in paths:
        m = load_map(path)
        if abs(m.origin[2]) > 1e-9:
            raise MapFileError(
                path, "origin", f"yaw {m.origin[2]} is not supported: save the map with yaw 0"
            )
        maps.append(m)
    margin = robot_radius + clearance
    grids = build_grids(
        [m.blocked(u) for m, u in zip(maps, unknown)],
        [m.resolution for m in maps],
        [m.origin[:2] for m in maps],
        margin=margin,
        reach=robot_radius + max_step,
        clear=max(margin, CLEARANCE_EXACT),
    )
    for path, n in zip(paths, np.asarray(grids.num_cells)):
        if n == 0:
            raise MapFileError(
                path, "image", f"no free cell fits a robot of radius {robot_radius} m + clearance"
            )
    return grids


def map_world(grids: GridMaps, g: jax.Array, spec: ScenarioSpec) -> World:
    """The world of map ``g``: its bounds, the 4 walls round them, no other primitive."""
    origin, size = grids.origin[g], grids.size[g]
    walls = arena_walls(size) + jnp.tile(origin, 2)
    segs = jnp.zeros((spec.max_segments, 4)).at[:4].set(walls)
    return World(
        segments=segs.astype(jnp.float32),
        segment_mask=jnp.arange(spec.max_segments) < 4,
        circles=jnp.zeros((spec.max_circles, 3), jnp.float32),
        circle_mask=jnp.zeros((spec.max_circles,), bool),
        bounds=jnp.concatenate([origin, origin + size]).astype(jnp.float32),
        boxes=jnp.zeros((spec.max_boxes, 4), jnp.float32),
        box_mask=jnp.zeros((spec.max_boxes,), bool),
        grid=jnp.asarray(g, jnp.int32),
    )


def generate(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
    """A world on one of the maps, agents placed in its reachable free space."""
    grids = params.grids
    k_map, k_lim, k_place, k_theta = jax.random.split(key, 4)
    first, count = spec.map_range  # a mixture's map entry: its own maps of the grids
    g = first + jax.random.randint(k_map, (), 0, count or grids.num_cells.shape[0])
    world = map_world(grids, g, spec)
    n = spec.num_agents
    radius, max_v = draw_agent_limits(k_lim, n, params)
    if spec.starts:
        start = jnp.asarray(spec.starts, jnp.float32)
        goal = jnp.asarray(spec.goals, jnp.float32)
        agents = make_agents(start[:, :2], start[:, 2], goal, radius, max_v)
        return world, agents, empty_pedestrians(spec.max_pedestrians)
    res, origin = grids.resolution[g], grids.origin[g]

    def draw(k: jax.Array, count: int, margin: jax.Array) -> jax.Array:
        k_cell, k_jit = jax.random.split(k)
        i = jax.random.randint(k_cell, (count,), 0, grids.num_cells[g])
        cell = grids.cells[g, i].astype(jnp.float32)
        return origin + (cell + jax.random.uniform(k_jit, (count, 2))) * res

    def free(points: jax.Array, margin: jax.Array) -> jax.Array:
        return clear_of_world(world, points, margin, grids)

    starts, goals = place_in_free_space(
        k_place,
        radius,
        world.bounds[:2],
        world.bounds[2:],
        params.scenario.min_goal_distance,
        params.scenario.clearance,
        free,
        draw,
    )
    theta = jax.random.uniform(k_theta, (n,), minval=-jnp.pi, maxval=jnp.pi)
    agents = make_agents(starts, theta, goals, radius, max_v)
    return world, agents, empty_pedestrians(spec.max_pedestrians)


def _check(cfg: EnvConfig, spec: ScenarioSpec) -> None:
    if spec.max_segments < 4:
        raise ConfigError("env.scenario.max_segments", "map needs >= 4 (the map's edges)")
    if spec.starts and len(spec.starts) != spec.num_agents:
        raise ConfigError(
            "env.scenario.starts", f"give one row per agent ({spec.num_agents}), or none"
        )


register("map", generate, _check, example=("env.scenario.map=maps/office.yaml",))

__all__ = [
    "CLEARANCE_EXACT",
    "OccupancyMap",
    "generate",
    "load_map_grids",
    "load_maps",
    "map_paths",
    "map_world",
]
