"""The scenario registry: every world generator, its capacity check and a small example.

A scenario is registered next to its generator with :func:`register`; the simulator
looks names up here, and the tests and docs iterate :data:`SCENARIOS`, so a new
generator is validated (generated worlds are collision-free, starts and goals clear)
as soon as it is registered with an ``example``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax

from jaxnav.config import ConfigError, EnvConfig
from jaxnav.scenarios.common import ScenarioSpec
from jaxnav.sim.types import EnvParams

# generate(key, params, spec) -> (World, Agents, Pedestrians); pure and jittable
Generator = Callable[[jax.Array, EnvParams, ScenarioSpec], tuple]
# check(cfg, spec) raises ConfigError (naming env.<key>) when the padded sizes of the
# config cannot hold the scenario's worlds
Check = Callable[[EnvConfig, ScenarioSpec], None]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A registered world source.

    Attributes:
        name: the ``env.scenario.name`` that selects it.
        generate: the generator.
        check: the capacity check, run when an env is built.
        example: config overrides of a small valid setup (tests iterate these).
    """

    name: str
    generate: Generator
    check: Check
    example: tuple[str, ...] = ()


SCENARIOS: dict[str, Scenario] = {}


def _no_check(cfg: EnvConfig, spec: ScenarioSpec) -> None:
    return None


def register(
    name: str, generate: Generator, check: Check | None = None, example: tuple[str, ...] = ()
) -> Scenario:
    """Register a scenario under ``name`` (replacing one of the same name)."""
    scenario = Scenario(name, generate, check or _no_check, tuple(example))
    SCENARIOS[name] = scenario
    return scenario


def needs(segments: int | Callable[[ScenarioSpec], int] = 4, circles: int = 0) -> Check:
    """A check for layouts with a fixed number of walls (``segments``, or a function of
    the spec) and pillars."""

    def check(cfg: EnvConfig, spec: ScenarioSpec) -> None:
        need_s = segments(spec) if callable(segments) else segments
        name = cfg.scenario.name
        if spec.max_segments < need_s:
            raise ConfigError("env.scenario.max_segments", f"{name} needs >= {need_s}")
        if spec.max_circles < circles:
            raise ConfigError("env.scenario.max_circles", f"{name} needs >= {circles}")

    return check


def spec_of(cfg: EnvConfig) -> ScenarioSpec:
    """The static facts of ``cfg``'s worlds (padded sizes, grid cells, room layout)."""
    sc = cfg.scenario
    cells = (int(sc.arena[0] // sc.cell_size), int(sc.arena[1] // sc.cell_size))
    return ScenarioSpec(
        num_agents=cfg.num_agents,
        max_segments=sc.max_segments,
        max_circles=sc.max_circles,
        max_pedestrians=sc.max_pedestrians,
        max_boxes=sc.max_boxes,
        grid_cells=cells,
        grid_blocks=round(sc.grid_fill * cells[0] * cells[1]),
        cell_size=sc.cell_size,
        rooms=sc.rooms,
        door_width=sc.door_width,
        corridor_width=sc.corridor_width,
        grid_primitive=sc.grid_primitive,
        starts=sc.starts,
        goals=sc.goals,
    )


def scenario(name: str) -> Scenario:
    """The registered scenario ``name``; a ConfigError naming the choices otherwise."""
    if name not in SCENARIOS:
        raise ConfigError(
            "env.scenario.name", f"unknown scenario, choose from {(*SCENARIOS, 'file')}"
        )
    return SCENARIOS[name]


__all__ = [
    "SCENARIOS",
    "Check",
    "Generator",
    "Scenario",
    "needs",
    "register",
    "scenario",
    "spec_of",
]
