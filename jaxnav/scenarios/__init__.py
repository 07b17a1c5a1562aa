"""Where worlds come from. ``SCENARIOS[name].generate(key, params, spec)`` makes one world
(see :mod:`jaxnav.scenarios.registry`; add one with :func:`register`).

Names: ``random-obstacles`` (single-robot default), ``circle-swap``, ``crossings``,
``grid`` (JaxNav-style block rooms), the structured worlds of
:mod:`jaxnav.scenarios.structured` (``rooms``, ``corridor``, ``turtlebot3-world``,
``stage1`` .. ``stage5``), ``file`` (a YAML world, see
:mod:`jaxnav.scenarios.world_file`) and ``map`` (a ROS occupancy-grid map, see
:mod:`jaxnav.scenarios.map_world` and :mod:`jaxnav.scenarios.map_file`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.scenarios import generators as _generators  # noqa: F401  (registers)
from jaxnav.scenarios import map_world as _map_world  # noqa: F401  (registers)
from jaxnav.scenarios import structured as _structured  # noqa: F401  (registers)
from jaxnav.scenarios.common import ScenarioSpec, draw_agent_limits, empty_pedestrians, make_agents
from jaxnav.scenarios.map_file import MapFileError, OccupancyMap, load_map, save_map
from jaxnav.scenarios.registry import SCENARIOS, Generator, Scenario, register, scenario, spec_of
from jaxnav.scenarios.world_file import WorldFile, WorldFileError, load_world_file
from jaxnav.sim.types import EnvParams, World


def file_generator(wf: WorldFile) -> Generator:
    """A generator that always returns the world of a file (agents' unspecified radius
    and top speed are drawn from the dynamics preset)."""

    def generate(key: jax.Array, params: EnvParams, spec: ScenarioSpec):
        radius, max_v = draw_agent_limits(key, spec.num_agents, params)
        r = jnp.where(jnp.isnan(wf.radius), radius, wf.radius)
        v = jnp.where(jnp.isnan(wf.max_v), max_v, wf.max_v)
        world = World(
            segments=jnp.asarray(wf.segments),
            segment_mask=jnp.asarray(wf.segment_mask),
            circles=jnp.asarray(wf.circles),
            circle_mask=jnp.asarray(wf.circle_mask),
            bounds=jnp.array([0.0, 0.0, *wf.arena.tolist()], jnp.float32),
            boxes=jnp.asarray(wf.boxes),
            box_mask=jnp.asarray(wf.box_mask),
        )
        agents = make_agents(
            jnp.asarray(wf.start), jnp.asarray(wf.heading), jnp.asarray(wf.goal), r, v
        )
        return world, agents, empty_pedestrians(spec.max_pedestrians)

    return generate


__all__ = [
    "SCENARIOS",
    "Generator",
    "MapFileError",
    "OccupancyMap",
    "Scenario",
    "ScenarioSpec",
    "WorldFile",
    "WorldFileError",
    "file_generator",
    "load_map",
    "load_world_file",
    "register",
    "save_map",
    "scenario",
    "spec_of",
]
