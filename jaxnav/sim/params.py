"""``EnvParams`` from an ``EnvConfig`` in one generic step.

Each params group (:class:`RobotParams`, :class:`LidarParams`, ...) mirrors one config
section: a group's field takes the same-named field of its section, as int32 where the
config declares an int and float32 otherwise. Only what the config states differently
is derived by hand (the robot preset, reward weights from a preset, latencies in whole
steps). Adding a knob is then a config field plus a params field of the same name (a
robot limit that the dynamics presets also define goes into ``DynamicsPreset`` too).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from jaxnav.config import EnvConfig
from jaxnav.sim.dynamics import robot_limits
from jaxnav.sim.reward import preset_weights
from jaxnav.sim.types import (
    EnvParams,
    LidarParams,
    RewardParams,
    RobotParams,
    SafetyParams,
    ScenarioParams,
    SensorParams,
)


def latency_steps(seconds: float, dt: float) -> int:
    """A latency in seconds as whole steps of ``dt``, rounded up (80 ms at dt = 0.2 s is
    one step; a hair over a whole number of steps does not add one)."""
    return math.ceil(seconds / dt - 1e-9)


def _is_int(annotation: Any) -> bool:
    # config annotations are strings under `from __future__ import annotations`
    return "int" in str(annotation)


def section_params(cls: type, section: Any, **derived: Any):
    """An instance of the params group ``cls`` whose fields come from the same-named
    fields of the config ``section`` (a dataclass), or from ``derived`` where given.

    Raises:
        KeyError: a field of ``cls`` is neither in ``section`` nor in ``derived`` (a
            programming error: name the params field like its config field).
    """
    types = {f.name: f.type for f in dataclasses.fields(section)}
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in derived:
            values[f.name] = jnp.asarray(derived[f.name])
            continue
        if f.name not in types:
            raise KeyError(f"{cls.__name__}.{f.name} has no field of that name in the config")
        dtype = jnp.int32 if _is_int(types[f.name]) else jnp.float32
        values[f.name] = jnp.asarray(getattr(section, f.name), dtype)
    return cls(**values)


def env_params(cfg: EnvConfig, arena: Any = None, ped_track: tuple | None = None) -> EnvParams:
    """The default params of ``cfg``.

    Args:
        cfg: the ``env`` section.
        arena: (2,) m, overrides ``cfg.scenario.arena`` (a world file sets its own).
        ped_track: recorded pedestrian tracks for ``pedestrian_motion=replay``.
    """
    robot = robot_limits(cfg.dynamics, cfg.robot)
    s, f32 = cfg.sensors, lambda x: np.asarray(x, np.float32)
    steps = lambda r: np.asarray([latency_steps(t, cfg.dt) for t in r], np.int32)
    return EnvParams(
        dt=jnp.float32(cfg.dt),
        max_steps=jnp.int32(cfg.max_steps),
        goal_tolerance=jnp.float32(cfg.goal_tolerance),
        # the preset's limits with the config's overrides; a robot field no preset
        # defines comes from env.robot like any other section's
        robot=section_params(
            RobotParams,
            cfg.robot,
            **{k: f32(getattr(robot, k)) for k in _fields(RobotParams) if hasattr(robot, k)},
        ),
        lidar=section_params(LidarParams, cfg.lidar),
        sensors=section_params(
            SensorParams, s, obs_delay=steps(s.obs_latency), act_delay=steps(s.act_latency)
        ),
        reward=section_params(
            RewardParams, cfg.reward, weights=preset_weights(cfg.reward.preset, cfg.reward.weights)
        ),
        scenario=section_params(
            ScenarioParams,
            cfg.scenario,
            num_present=np.int32(cfg.num_agents),
            **({} if arena is None else {"arena": f32(arena)}),
        ),
        safety=section_params(SafetyParams, cfg.safety),
        ped_track=None if ped_track is None else tuple(jnp.asarray(a) for a in ped_track),
    )


def _fields(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def get_path(params: Any, path: str) -> Any:
    """``params.robot.max_w`` for ``path="robot.max_w"``."""
    for part in path.split("."):
        params = getattr(params, part)
    return params


def replace_path(params: Any, path: str, value: Any) -> Any:
    """A copy of ``params`` with the (dotted) field ``path`` set to ``value``."""
    head, _, rest = path.partition(".")
    if not rest:
        return params.replace(**{head: value})
    return params.replace(**{head: replace_path(getattr(params, head), rest, value)})


__all__ = ["env_params", "get_path", "latency_steps", "replace_path", "section_params"]
