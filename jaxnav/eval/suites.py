"""Frozen evaluation suites: seeded, versioned sets of worlds every controller is judged on.

A suite fixes the worlds (scenario and its settings), the number of agents and the time
limit; the policy brings its own sensors, robot, observation and actions (its training
config), so one suite scores policies trained under different settings alike. Changing
what a suite generates bumps its ``version`` (recorded in ``eval.json``); episode ``i``
of a suite always comes from the same key, so two evaluations of one suite see the same
worlds, whatever else changed.

Families (``SUITES`` lists them all; generation rules are in the README):

* single robot: ``random-obstacles``, ``stage1``..``stage5``, ``turtlebot3-world``,
  ``rooms``, ``corridor``;
* multi-robot, decentralized: ``circle-N`` (N on a ring, antipodal goals) and
  ``crossing-N`` (GA3C-CADRL-style random interacting cases in open space: radius
  0.2-0.8 m and top speed 0.5-1.5 m/s drawn per agent, straight paths that come close;
  ``crossing-1`` is one robot alone);
* crowd: ``crowd-N`` (one robot among N pedestrians steered by ORCA, which treat the
  robot as one of them) and ``replay`` (pedestrians from a recorded CSV track).
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from pathlib import Path
from typing import Any

import jax

from jaxnav.config import ConfigError, EnvConfig, from_dict, to_dict
from jaxnav.sim.dynamics import robot_limits

DATA = Path(__file__).parent / "data"


@dataclasses.dataclass(frozen=True)
class Suite:
    """One frozen suite.

    Attributes:
        name: what ``suite=`` selects.
        family: ``single``, ``multi`` or ``crowd`` (the report groups bar charts by it).
        env: overrides of the env config: ``scenario`` replaces the policy's scenario
            section wholesale (defaults plus these keys); other keys (``num_agents``,
            ``robot``) are merged over the policy's.
        horizon_m: the longest straight-line trip of the suite (m); the time limit is
            ``time_factor * horizon_m / v`` with v the slowest top speed of its robots.
        episodes: default number of episodes (worlds).
        version: bumped whenever the worlds it generates change.
        description: one line for the README and the report.
    """

    name: str
    family: str
    env: dict[str, Any]
    horizon_m: float
    episodes: int = 500
    time_factor: float = 3.0
    version: int = 1
    description: str = ""

    @property
    def seed(self) -> int:
        """The suite's own key stream (stable across Python runs, unlike ``hash``)."""
        return zlib.crc32(f"{self.name}/v{self.version}".encode()) & 0x7FFFFFFF

    def keys(self, episodes: int, seed: int = 0) -> jax.Array:
        """(episodes, 2) per-episode keys: episode i is the same world for every
        evaluation with the same ``seed``."""
        root = jax.random.fold_in(jax.random.PRNGKey(self.seed), seed)
        return jax.vmap(lambda i: jax.random.fold_in(root, i))(jax.numpy.arange(episodes))


SUITES: dict[str, Suite] = {}


def register_suite(suite: Suite) -> Suite:
    """Add (or replace) a suite under its name."""
    SUITES[suite.name] = suite
    return suite


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def suite_env(
    suite: Suite, policy_env: EnvConfig | None, overrides: dict | None = None
) -> EnvConfig:
    """The env config of ``suite`` for a policy trained with ``policy_env`` (defaults for
    a baseline), with the user's ``overrides`` (a nested env mapping) applied last.

    Sensors, robot, observation, actions, dynamics and the safety shield stay the
    policy's; the scenario, agent count and time limit are the suite's (every robot
    present: a policy's ``agents_range`` is a training device, like domain
    randomization, which is off).
    """
    base = to_dict(policy_env if policy_env is not None else EnvConfig())
    default_scenario = to_dict(EnvConfig().scenario)
    data = _merge(base, {k: v for k, v in suite.env.items() if k != "scenario"})
    data["scenario"] = _merge(default_scenario, suite.env.get("scenario", {}))
    data["randomize"] = {}
    data["agents_range"] = None
    if overrides:
        data = _merge(data, overrides)
    cfg = from_dict(EnvConfig, data, "env")
    limits = robot_limits(cfg.dynamics, cfg.robot)
    slowest = float(limits.max_v[0])
    steps = math.ceil(suite.time_factor * suite.horizon_m / max(slowest, 1e-3) / cfg.dt)
    if not (overrides and "max_steps" in overrides):
        cfg = dataclasses.replace(cfg, max_steps=steps)
    return cfg


def get_suite(name: str) -> Suite:
    """The suite called ``name``; ``replay:PATH.csv`` replays a user's crowd track,
    ``map:PATH.yaml`` runs a single robot on a user's ROS map (starts and goals drawn in
    its reachable free space; the time limit from the map's width plus height)."""
    if name.startswith("map:"):
        from jaxnav.scenarios.map_file import load_map
        from jaxnav.scenarios.map_world import resolve_map

        path = resolve_map(name.split(":", 1)[1])
        w, h = load_map(path).size
        return Suite(
            name,
            "single",
            {"num_agents": 1, "scenario": {"name": "map", "map": path}},
            horizon_m=float(w + h),
            episodes=300,
            description=f"a robot on the ROS map {path} ({w:g} x {h:g} m)",
        )
    if name.startswith("replay:"):
        path = Path(name.split(":", 1)[1]).expanduser()
        if not path.exists():
            raise ConfigError("suite", f"{name}: no such pedestrian CSV file {path}")
        base = SUITES["replay"]
        scenario = dict(base.env["scenario"], pedestrian_file=str(path))
        return dataclasses.replace(base, name=name, env=dict(base.env, scenario=scenario))
    if name not in SUITES:
        raise ConfigError("suite", f"unknown suite {name!r} (known: {', '.join(SUITES)})")
    return SUITES[name]


# -- the suites ------------------------------------------------------------------------
_ROOMY = {"max_segments": 20, "max_circles": 9}
register_suite(
    Suite(
        "random-obstacles",
        "single",
        {"num_agents": 1, "scenario": {"name": "random-obstacles"}},
        horizon_m=4.0,
        episodes=1000,
        description="4 x 4 m, 2-6 pillars (r 0.1-0.3 m), 0-2 walls (0.5-1.5 m), goal >= 1.5 m",
    )
)
for _n, _extra, _arena, _desc in (
    (1, {}, (4.0, 4.0), "an empty 4 x 4 m room"),
    (2, {}, (4.0, 4.0), "4 x 4 m, four fixed pillars"),
    (3, {}, (4.0, 4.0), "4 x 4 m, two baffle walls"),
    (
        4,
        {"max_pedestrians": 4, "num_pedestrians": [4, 4]},
        (4.0, 4.0),
        "4 x 4 m, four bouncing moving discs",
    ),
    (5, {}, (8.0, 6.0), "8 x 6 m house: rooms, doors and pillars"),
):
    register_suite(
        Suite(
            f"stage{_n}",
            "single",
            {
                "num_agents": 1,
                "scenario": {"name": f"stage{_n}", "arena": list(_arena), **_ROOMY, **_extra},
            },
            horizon_m=max(_arena),
            description=f"TurtleBot3 stage {_n}: {_desc}",
        )
    )
for _name, _extra, _desc in (
    ("turtlebot3-world", {}, "the TurtleBot3 world: hexagonal wall, 3 x 3 pillars"),
    ("rooms", {"arena": [6.0, 6.0], "rooms": [2, 2]}, "6 x 6 m, 2 x 2 rooms joined by doors"),
    ("corridor", {"arena": [6.0, 5.0], "rooms": [3, 1]}, "6 x 5 m corridor, 3 rooms a side"),
):
    register_suite(
        Suite(
            _name,
            "single",
            {"num_agents": 1, "scenario": {"name": _name, **_ROOMY, **_extra}},
            horizon_m=6.0,
            description=_desc,
        )
    )
for _n, _r in ((4, 2.0), (6, 3.0), (10, 4.0), (20, 6.0)):
    register_suite(
        Suite(
            f"circle-{_n}",
            "multi",
            {
                "num_agents": _n,
                "scenario": {
                    "name": "circle-swap",
                    "arena": [2 * _r + 3, 2 * _r + 3],
                    "swap_radius": _r,
                },
            },
            horizon_m=2 * _r,
            episodes=100,
            description=f"{_n} robots on a ring of radius {_r:g} m swap to antipodal goals",
        )
    )
for _n in (1, 2, 3, 4, 5, 6, 8, 10):
    _side = 8.0 if _n <= 4 else 10.0 if _n <= 6 else 12.0
    register_suite(
        Suite(
            f"crossing-{_n}",
            "multi",
            {
                "num_agents": _n,
                "robot": {"radius": [0.2, 0.8], "max_v": [0.5, 1.5]},
                "scenario": {
                    "name": "crossings",
                    "arena": [_side, _side],
                    "min_goal_distance": 3.0,
                },
            },
            horizon_m=_side,
            description=(
                f"{_n} robots, GA3C-CADRL-style random crossing cases in a {_side:g} m"
                " square (radius 0.2-0.8 m, top speed 0.5-1.5 m/s per robot)"
                if _n > 1
                # a multi-robot policy with nobody in its neighbour slots, as a robot
                # whose neighbours' tracks drop out, or the last one still driving
                else "one robot alone in an open 8 m square (radius 0.2-0.8 m, top speed"
                " 0.5-1.5 m/s, goal at least 3 m away)"
            ),
        )
    )
for _n, _side in ((5, 6.0), (10, 8.0), (20, 10.0)):
    register_suite(
        Suite(
            f"crowd-{_n}",
            "crowd",
            {
                "num_agents": 1,
                "scenario": {
                    "name": "random-obstacles",
                    "arena": [_side, _side],
                    "num_circles": [0, 0],
                    "num_walls": [0, 0],
                    "min_goal_distance": _side / 2,
                    "max_pedestrians": _n,
                    "num_pedestrians": [_n, _n],
                    "pedestrian_speed": [0.3, 0.8],
                    "pedestrian_motion": "policy",
                    "num_waypoints": 4,
                },
            },
            horizon_m=_side,
            description=f"one robot among {_n} ORCA pedestrians (0.3-0.8 m/s) walking "
            f"loops in an open {_side:g} m square",
        )
    )
register_suite(
    Suite(
        "replay",
        "crowd",
        {
            "num_agents": 1,
            "scenario": {
                "name": "random-obstacles",
                "arena": [8.0, 8.0],
                "num_circles": [0, 0],
                "num_walls": [0, 0],
                "min_goal_distance": 4.0,
                "max_pedestrians": 6,
                "pedestrian_motion": "replay",
                "pedestrian_file": str(DATA / "crowd.csv"),
            },
        },
        horizon_m=8.0,
        description="one robot crossing an 8 m square among 6 pedestrians replayed from "
        "a recorded track (replay:PATH.csv for your own)",
    )
)
