"""Typed, frozen configuration: YAML files plus dotted ``key=value`` overrides.

Every section is a frozen dataclass. :func:`load_config` reads a YAML file (a path, or
the bare name of a config shipped with the package), applies overrides such as
``env.num_agents=4``, and converts the result field by field, so an unknown key, a
wrong type or an impossible value fails with a :class:`ConfigError` naming the dotted
key. Validation of a value's range lives in each section's ``__post_init__``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

CONFIG_DIR = Path(__file__).parent / "configs"


class ConfigError(ValueError):
    """A bad configuration value. ``key`` is the dotted path of the offending field."""

    def __init__(self, key: str, message: str):
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}" if key else message)

    def prefixed(self, prefix: str) -> ConfigError:
        key = f"{prefix}.{self.key}" if prefix and self.key else (prefix or self.key)
        return ConfigError(key, self.message)


def _require(cond: bool, key: str, message: str) -> None:
    if not cond:
        raise ConfigError(key, message)


def _range_ok(r: tuple[float, float]) -> bool:
    return r[0] <= r[1]


# ---------------------------------------------------------------------------------------
# Environment sections
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LidarConfig:
    """A planar lidar. Beams are spread evenly over ``fov``, centred on the heading."""

    num_beams: int = 24
    fov: float = 2 * math.pi  # radians
    max_range: float = 3.5  # m (LDS-01)
    min_range: float = 0.12  # m

    def __post_init__(self) -> None:
        _require(self.num_beams >= 1, "num_beams", f"must be >= 1, got {self.num_beams}")
        _require(0 < self.fov <= 2 * math.pi + 1e-6, "fov", "must be in (0, 2*pi] radians")
        _require(self.max_range > 0, "max_range", "must be > 0 m")
        _require(0 <= self.min_range < self.max_range, "min_range", "must be in [0, max_range) m")


@dataclass(frozen=True)
class RobotConfig:
    """Overrides of the dynamics preset. ``None`` keeps the preset's value.

    Ranges are ``[lo, hi]`` drawn uniformly per agent at reset (a number means lo = hi).
    """

    radius: tuple[float, float] | None = None  # m
    max_v: tuple[float, float] | None = None  # m/s (preferred / top speed)
    min_v: float | None = None  # m/s (negative: reversing allowed)
    max_w: float | None = None  # rad/s
    max_acc_v: float | None = None  # m/s^2
    max_acc_w: float | None = None  # rad/s^2

    def __post_init__(self) -> None:
        for name in ("radius", "max_v"):
            r = getattr(self, name)
            if r is not None:
                _require(r[0] > 0 and _range_ok(r), name, "must be a range 0 < lo <= hi")
        for name in ("max_w", "max_acc_v", "max_acc_w"):
            v = getattr(self, name)
            if v is not None:
                _require(v > 0, name, f"must be > 0, got {v}")


@dataclass(frozen=True)
class ScenarioConfig:
    """Where worlds come from (see :mod:`jaxnav.scenarios`)."""

    name: str = "random-obstacles"
    arena: tuple[float, float] = (4.0, 4.0)  # width, height in m
    max_segments: int = 8  # padded number of wall segments (the 4 arena walls included)
    max_circles: int = 8  # padded number of pillars
    num_circles: tuple[int, int] = (2, 6)  # drawn per world
    num_walls: tuple[int, int] = (0, 2)  # inner wall segments drawn per world
    circle_radius: tuple[float, float] = (0.1, 0.3)  # m
    wall_length: tuple[float, float] = (0.5, 1.5)  # m
    clearance: float = 0.2  # m of free space around starts and goals, beyond the radius
    min_goal_distance: float = 1.5  # m between an agent's start and goal
    swap_radius: float = 2.0  # m, circle-swap ring radius
    file: str = ""  # YAML world file, for name=file
    bank_size: int = 0  # > 0: resets draw from this many pre-generated worlds
    max_pedestrians: int = 0  # padded number of moving discs
    num_pedestrians: tuple[int, int] = (0, 0)  # drawn per world (<= max_pedestrians)
    pedestrian_speed: tuple[float, float] = (0.3, 1.0)  # m/s, constant velocity
    pedestrian_radius: tuple[float, float] = (0.2, 0.3)  # m
    # constant (bounce off walls) | waypoints (loop) | replay (CSV) | policy (a function
    # given to make_env(..., pedestrian_policy=f), see jaxnav.sim.pedestrians); models are
    # registered in jaxnav.sim.pedestrians.MOTIONS
    pedestrian_motion: str = "constant"
    num_waypoints: int = 4  # waypoints per pedestrian loop
    pedestrian_file: str = ""  # CSV of t, id, x, y rows for pedestrian_motion=replay
    # m of personal space the ORCA pedestrians of pedestrian_motion=policy keep from a
    # robot's disc (0: they graze it, and walk into a robot that stands still)
    pedestrian_margin: float = 0.1
    grid_fill: float = 0.3  # grid: fraction of cells that are walled blocks
    cell_size: float = 1.0  # grid: cell edge (m)
    grid_primitive: str = "boxes"  # grid blocks as solid boxes, or as 4 wall segments each
    max_boxes: int = 0  # padded number of solid boxes (grid blocks, world-file boxes)
    rooms: tuple[int, int] = (2, 2)  # rooms: rooms along x and y; corridor: rooms per side
    door_width: float = 0.9  # m, rooms / corridor / stage5 doorways
    corridor_width: float = 1.2  # m
    # failures.npz of python -m jaxnav.eval: resets also draw its failed cases (worlds and
    # agents; pedestrians are drawn afresh), each failure_weight times as often as a fresh
    # world: with probability failure_weight / (1 + failure_weight)
    failure_bank: str = ""
    failure_weight: float = 3.0
    # name=map: a ROS map (map.yaml + PGM/PNG, as map_server reads it) as the world, or
    # several (maps=[a.yaml, b.yaml]: each world draws one); unknown cells are obstacles
    # or free space (map_unknown)
    map: str = ""
    maps: tuple[str, ...] = ()
    map_unknown: str = "obstacle"
    # name=map: fixed starts [[x, y, heading], ...] and goals [[x, y], ...] (m, rad, in
    # the map's frame), one per agent; empty: drawn in the reachable free space
    starts: tuple[tuple[float, ...], ...] = ()
    goals: tuple[tuple[float, ...], ...] = ()
    # a world mixture (jaxnav.scenarios.mixture): entries [{name: stage3, weight: 2, ...}],
    # each this section's fields (other than mix) overridden by the entry's; every world
    # draws one entry at reset, with probability weight / sum of weights
    mix: tuple[dict[str, Any], ...] = ()

    def mix_entries(self) -> tuple[tuple[ScenarioConfig, float, tuple[int, int] | None], ...]:
        """The mixture's (scenario, weight, agents_range) entries, validated (() without
        a mixture).

        Raises:
            ConfigError: naming ``mix[i].<key>`` of the first bad entry.
        """
        from jaxnav.scenarios.mixture import mix_entries

        return mix_entries(self)

    def __post_init__(self) -> None:
        if self.mix:
            self.mix_entries()
        _require(self.arena[0] > 0 and self.arena[1] > 0, "arena", "must be positive (m)")
        _require(self.max_segments >= 0, "max_segments", "must be >= 0")
        _require(self.max_circles >= 0, "max_circles", "must be >= 0")
        for name, cap in (("num_circles", self.max_circles), ("num_walls", self.max_segments)):
            lo, hi = getattr(self, name)
            _require(0 <= lo <= hi, name, "must be a range 0 <= lo <= hi")
            _require(hi <= cap, name, f"upper bound {hi} exceeds the padded size {cap}")
        for name in ("circle_radius", "wall_length"):
            r = getattr(self, name)
            _require(r[0] > 0 and _range_ok(r), name, "must be a range 0 < lo <= hi")
        _require(self.clearance >= 0, "clearance", "must be >= 0 m")
        _require(self.min_goal_distance >= 0, "min_goal_distance", "must be >= 0 m")
        _require(self.swap_radius > 0, "swap_radius", "must be > 0 m")
        _require(self.bank_size >= 0, "bank_size", "must be >= 0")
        _require(self.max_pedestrians >= 0, "max_pedestrians", "must be >= 0")
        lo, hi = self.num_pedestrians
        _require(0 <= lo <= hi, "num_pedestrians", "must be a range 0 <= lo <= hi")
        _require(
            hi <= self.max_pedestrians,
            "num_pedestrians",
            f"upper bound {hi} exceeds max_pedestrians={self.max_pedestrians}",
        )
        _require(
            0 <= self.pedestrian_speed[0] <= self.pedestrian_speed[1],
            "pedestrian_speed",
            "must be a range 0 <= lo <= hi (m/s)",
        )
        _require(
            0 < self.pedestrian_radius[0] <= self.pedestrian_radius[1],
            "pedestrian_radius",
            "must be a range 0 < lo <= hi (m)",
        )
        _require(self.pedestrian_margin >= 0, "pedestrian_margin", "must be >= 0 m")
        _require(0 <= self.grid_fill < 1, "grid_fill", "must be in [0, 1)")
        _require(self.cell_size > 0, "cell_size", "must be > 0 m")
        _require(
            self.grid_primitive in ("boxes", "segments"), "grid_primitive", "boxes or segments"
        )
        _require(self.max_boxes >= 0, "max_boxes", "must be >= 0")
        _require(self.rooms[0] >= 1 and self.rooms[1] >= 1, "rooms", "must be >= 1 each")
        _require(self.door_width > 0, "door_width", "must be > 0 m")
        _require(self.corridor_width > 0, "corridor_width", "must be > 0 m")
        _require(self.failure_weight >= 0, "failure_weight", "must be >= 0")
        from jaxnav.sim.pedestrians import MOTIONS

        motions = tuple(MOTIONS)
        _require(self.pedestrian_motion in motions, "pedestrian_motion", f"choose from {motions}")
        _require(
            self.name != "file" or bool(self.file), "file", "name=file needs scenario.file=PATH"
        )
        _require(
            self.name != "map" or bool(self.map) != bool(self.maps),
            "map",
            "name=map needs scenario.map=PATH.yaml or scenario.maps=[a.yaml, ...] (one of them)",
        )
        _require(self.map_unknown in ("obstacle", "free"), "map_unknown", "obstacle or free")
        _require(all(len(s) == 3 for s in self.starts), "starts", "rows of [x, y, heading]")
        _require(all(len(g) == 2 for g in self.goals), "goals", "rows of [x, y]")
        _require(len(self.starts) == len(self.goals), "goals", "one goal per start")


@dataclass(frozen=True)
class ObservationConfig:
    """Optional observation parts (see :mod:`jaxnav.sim.observation`)."""

    num_neighbors: int = 0  # K nearest other discs (robots, pedestrians), CADRL-style
    frame_stack: int = 1  # lidar frames stacked, oldest first (Long et al. 2018 use 3)
    # degrees either side of the goal bearing within which a lidar return farther than
    # the goal (distance + own radius) reads max range: what lies beyond the goal cannot
    # be hit on the way there (jaxnav.sim.observation.hide_beyond_goal); 0 keeps them
    hide_beyond_goal: float = 0.0
    # a pedestrian's neighbour slot carries flag 2 instead of a robot's 1, so the policy
    # can tell a disc that gives way (the same policy) from one that may not
    neighbor_kind: bool = False

    def __post_init__(self) -> None:
        _require(self.num_neighbors >= 0, "num_neighbors", "must be >= 0")
        _require(self.frame_stack >= 1, "frame_stack", "must be >= 1")
        _require(
            0.0 <= self.hide_beyond_goal <= 180.0,
            "hide_beyond_goal",
            "degrees in [0, 180] (0 keeps every return)",
        )
        _require(
            not self.neighbor_kind or self.num_neighbors > 0,
            "neighbor_kind",
            "marks pedestrians in the neighbour slots: set env.observation.num_neighbors >= 1",
        )


@dataclass(frozen=True)
class RewardConfig:
    """A named preset of term weights, with per-term overrides (see :mod:`jaxnav.sim.reward`)."""

    preset: str = "progress"
    weights: dict[str, float] = field(default_factory=dict)
    proximity_threshold: float = 0.2  # m of gap under which the proximity term is active
    approach_radius: float = 1.0  # m from the goal inside which the approach term counts
    # cells along the arena's longer side of the geodesic term's distance field (48 on a
    # 6 m arena: 12.5 cm); computed at reset, only when the term has a weight
    geodesic_cells: int = 48

    def __post_init__(self) -> None:
        from jaxnav.sim.reward import REWARD_PRESETS, TERMS

        _require(
            self.preset in REWARD_PRESETS,
            "preset",
            f"unknown preset, choose from {sorted(REWARD_PRESETS)}",
        )
        for k in self.weights:
            _require(k in TERMS, f"weights.{k}", f"unknown reward term, choose from {list(TERMS)}")
        _require(self.proximity_threshold >= 0, "proximity_threshold", "must be >= 0 m")
        _require(self.approach_radius > 0, "approach_radius", "must be > 0 m")
        _require(8 <= self.geodesic_cells <= 512, "geodesic_cells", "must be in 8..512")


@dataclass(frozen=True)
class SensorConfig:
    """Sensor and actuator realism (see :mod:`jaxnav.wrappers.realism`). Ranges
    ``[lo, hi]`` are drawn uniformly per world at reset (a number means lo = hi)."""

    range_noise: tuple[float, float] = (0.0, 0.0)  # (a, b): std = a + b * range (m)
    range_scale: tuple[float, float] = (1.0, 1.0)  # range scale drift (e.g. 0.97)
    angle_offset: tuple[float, float] = (0.0, 0.0)  # lidar mounting offset (rad)
    dropout: float = 0.0  # probability a beam has no return
    dropout_value: str = "max"  # max | inf | nan | zero: how a dropped beam is reported
    obs_latency: tuple[float, float] = (0.0, 0.0)  # s, rounded up to whole steps
    act_latency: tuple[float, float] = (0.0, 0.0)  # s, rounded up to whole steps
    odom_noise: float = 0.0  # std of noise on own velocity (normalized) and goal (m, rad)
    # neighbour tracks (env.observation.num_neighbors slots), as a fleet's shared odometry
    # or a people tracker delivers them: each slot's track missing at a step with
    # probability track_dropout, and all of a robot's tracks missing for a whole episode
    # with probability tracks_lost (drawn per robot at reset); a missing track is an
    # empty slot (the padding), the disc stays on the lidar
    track_dropout: float = 0.0
    tracks_lost: float = 0.0

    def __post_init__(self) -> None:
        _require(min(self.range_noise) >= 0, "range_noise", "must be >= 0")
        _require(0 <= self.track_dropout < 1, "track_dropout", "must be in [0, 1)")
        _require(0 <= self.tracks_lost <= 1, "tracks_lost", "must be in [0, 1]")
        _require(
            0 < self.range_scale[0] <= self.range_scale[1],
            "range_scale",
            "must be a range 0 < lo <= hi",
        )
        _require(_range_ok(self.angle_offset), "angle_offset", "must be a range lo <= hi")
        _require(0 <= self.dropout < 1, "dropout", "must be in [0, 1)")
        _require(
            self.dropout_value in ("max", "inf", "nan", "zero"),
            "dropout_value",
            "choose max, inf, nan or zero",
        )
        for name in ("obs_latency", "act_latency"):
            r = getattr(self, name)
            _require(0 <= r[0] <= r[1], name, "must be a range 0 <= lo <= hi (s)")
        _require(self.odom_noise >= 0, "odom_noise", "must be >= 0")


@dataclass(frozen=True)
class SafetyConfig:
    """A last-line safety stop in the simulator (see :mod:`jaxnav.wrappers.realism`)."""

    shield: bool = False
    stop_distance: float = 0.2  # m: nearest return in the front arc that stops forward motion
    front_arc: float = 0.5236  # rad: half-width of the front arc (30 degrees)
    penalty: float = 0.0  # reward added per intervention (negative to penalize)

    def __post_init__(self) -> None:
        _require(self.stop_distance > 0, "stop_distance", "must be > 0 m")
        _require(0 < self.front_arc <= math.pi, "front_arc", "must be in (0, pi] rad")


@dataclass(frozen=True)
class EnvConfig:
    """The simulator: robots, sensors, world source, observation and reward."""

    num_agents: int = 1  # robot slots per world (N, the most robots present)
    # [lo, hi]: the number of robots present, drawn uniformly per world at reset (the
    # other slots are absent: invisible, never colliding, masked out of every loss and
    # statistic); unset: all num_agents present
    agents_range: tuple[int, int] | None = None
    num_worlds: int = 64  # parallel worlds used by the trainers
    dynamics: str = "turtlebot3_burger"  # preset name, see jaxnav.sim.dynamics.ROBOT_PRESETS
    actions: str = "continuous"  # continuous | discrete5 | discrete11
    dt: float = 0.2  # s per step
    max_steps: int = 200  # time limit in steps (truncation)
    goal_tolerance: float = 0.2  # m between robot centre and goal
    autoreset: bool = True
    lidar: LidarConfig = field(default_factory=LidarConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    # domain randomization: scalar EnvParams fields -> [lo, hi] drawn per world at reset
    # (names in jaxnav.wrappers.realism.RANDOMIZABLE, e.g. max_w, lidar_max_range)
    randomize: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from jaxnav.sim.dynamics import ACTION_TYPES, ROBOT_PRESETS
        from jaxnav.wrappers.realism import RANDOMIZABLE

        _require(self.num_agents >= 1, "num_agents", f"must be >= 1, got {self.num_agents}")
        _require(self.num_worlds >= 1, "num_worlds", f"must be >= 1, got {self.num_worlds}")
        if self.agents_range is not None:
            lo, hi = self.agents_range
            _require(
                1 <= lo <= hi <= self.num_agents,
                "agents_range",
                f"must be [lo, hi] with 1 <= lo <= hi <= num_agents={self.num_agents} "
                "(raise env.num_agents, or unset agents_range for all robots)",
            )
        for i, (_, _, entry_range) in enumerate(self.scenario.mix_entries()):
            _require(
                entry_range is None or entry_range[1] <= self.num_agents,
                f"scenario.mix[{i}].agents_range",
                f"upper bound exceeds num_agents={self.num_agents} (raise env.num_agents "
                "or lower the entry's range)",
            )
        _require(
            self.dynamics in ROBOT_PRESETS,
            "dynamics",
            f"unknown preset, choose from {sorted(ROBOT_PRESETS)}",
        )
        _require(self.actions in ACTION_TYPES, "actions", f"choose from {list(ACTION_TYPES)}")
        _require(self.dt > 0, "dt", "must be > 0 s")
        _require(self.max_steps >= 1, "max_steps", "must be >= 1")
        _require(self.goal_tolerance > 0, "goal_tolerance", "must be > 0 m")
        tracks = [k for k in ("track_dropout", "tracks_lost") if getattr(self.sensors, k) > 0]
        _require(
            not tracks or self.observation.num_neighbors > 0,
            f"sensors.{tracks[0] if tracks else ''}",
            "neighbour tracks need neighbour slots: set env.observation.num_neighbors >= 1 "
            "(or leave track_dropout and tracks_lost at 0)",
        )
        for k, r in self.randomize.items():
            _require(
                k in RANDOMIZABLE,
                f"randomize.{k}",
                f"not a randomizable field (choose from {sorted(RANDOMIZABLE)})",
            )
            _require(r[0] <= r[1], f"randomize.{k}", "must be a range lo <= hi")


# ---------------------------------------------------------------------------------------
# Learning sections
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NetworkConfig:
    """Actor and critic networks (separate MLPs; optional 1D-conv lidar encoder)."""

    hidden: tuple[int, ...] = (256, 256)
    activation: str = "tanh"  # tanh | relu | elu | silu
    lidar_encoder: str = "mlp"  # mlp: the scan is a plain input; conv: circular 1D convs
    conv_channels: tuple[int, ...] = (16, 16)
    conv_kernel: int = 5
    # the observation's neighbour slots: flat (plain inputs, as the rest) | deepsets (a
    # per-neighbour MLP, pooled) | attention (SARL-style softmax over neighbours); the
    # set encoders take any number of slots (see jaxnav.networks.neighbors)
    neighbors: str = "flat"
    neighbor_hidden: tuple[int, ...] = (64, 64)  # the per-neighbour MLP
    neighbor_pool: str = "mean"  # deepsets pooling over valid neighbours: sum | mean | max

    def __post_init__(self) -> None:
        _require(
            len(self.hidden) >= 1 and min(self.hidden) >= 1,
            "hidden",
            "need >= 1 layer of >= 1 unit",
        )
        _require(
            self.activation in ("tanh", "relu", "elu", "silu"),
            "activation",
            "choose tanh, relu, elu or silu",
        )
        _require(self.lidar_encoder in ("mlp", "conv"), "lidar_encoder", "choose mlp or conv")
        _require(
            len(self.conv_channels) >= 1 and min(self.conv_channels) >= 1,
            "conv_channels",
            "need >= 1 layer of >= 1 channel",
        )
        _require(
            self.conv_kernel >= 1 and self.conv_kernel % 2 == 1,
            "conv_kernel",
            "must be odd and >= 1",
        )
        _require(
            self.neighbors in ("flat", "deepsets", "attention"),
            "neighbors",
            "choose flat, deepsets or attention",
        )
        _require(
            len(self.neighbor_hidden) >= 1 and min(self.neighbor_hidden) >= 1,
            "neighbor_hidden",
            "need >= 1 layer of >= 1 unit",
        )
        _require(
            self.neighbor_pool in ("sum", "mean", "max"), "neighbor_pool", "choose sum, mean or max"
        )


@dataclass(frozen=True)
class PPOConfig:
    """Proximal policy optimization (clipped surrogate, GAE)."""

    num_steps: int = 128  # rollout length per world per update
    num_epochs: int = 4
    num_minibatches: int = 4
    learning_rate: float = 3e-4
    anneal_lr: bool = True
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_eps: float = 0.2
    clip_value: bool = True
    vf_coef: float = 0.5
    ent_coef: float = 0.0
    max_grad_norm: float = 0.5
    target_kl: float | None = None  # stop the update's epochs early above this KL
    init_log_std: float = -0.5
    # how a continuous action sample becomes the env's command: "box" clips each
    # component to [-1, 1]; "disc" (holonomic robots) scales the (vx, vy) vector into the
    # unit disc, which keeps its direction (clipping each component turns a mean outside
    # the box toward the box's corners). Exported as the ``gaussian_disc`` head.
    action_bound: str = "box"
    normalize_obs: bool = True
    scale_rewards: bool = False  # divide rewards by a running std of the return

    def __post_init__(self) -> None:
        for name in ("num_steps", "num_epochs", "num_minibatches"):
            _require(getattr(self, name) >= 1, name, "must be >= 1")
        _require(self.learning_rate > 0, "learning_rate", "must be > 0")
        _require(0 < self.gamma <= 1, "gamma", "must be in (0, 1]")
        _require(0 <= self.gae_lambda <= 1, "gae_lambda", "must be in [0, 1]")
        _require(self.clip_eps > 0, "clip_eps", "must be > 0")
        _require(self.max_grad_norm > 0, "max_grad_norm", "must be > 0")
        _require(self.target_kl is None or self.target_kl > 0, "target_kl", "must be > 0")
        _require(self.action_bound in ("box", "disc"), "action_bound", "choose box or disc")

    def check_run(self, cfg: Config, name: str) -> None:
        """Checks against the rest of the run's config (``name``: this section's key)."""
        if self.action_bound == "disc":
            from jaxnav.sim.dynamics import robot_limits

            _require(
                cfg.env.actions == "continuous"
                and robot_limits(cfg.env.dynamics, cfg.env.robot).kind == "holonomic",
                f"{name}.action_bound",
                "disc needs continuous actions of a holonomic robot (env.dynamics=cadrl or "
                "holonomic); use box",
            )
        batch = self.num_steps * cfg.env.num_worlds * cfg.env.num_agents
        _require(
            batch % self.num_minibatches == 0,
            f"{name}.num_minibatches",
            f"must divide the batch num_steps*num_worlds*num_agents = {batch}",
        )


@dataclass(frozen=True)
class CurriculumConfig:
    """How training moves weight between ``env.scenario.mix`` entries (see
    :mod:`jaxnav.curriculum`)."""

    mode: str = "none"  # none | ladder (open entries in order) | success (weight 1 - success)
    promote_at: float = 0.8  # ladder: an entry's training success that opens the next one
    window: int = 200  # most recent finished episodes per entry its success is taken over
    floor: float = 0.05  # the least probability of an open entry
    # success: the most probability one entry takes (1: no cap); keeps an entry no policy
    # solves from taking most of the draws
    cap: float = 1.0

    def __post_init__(self) -> None:
        modes = ("none", "ladder", "success")
        _require(self.mode in modes, "mode", f"choose from {modes}")
        _require(0 < self.promote_at <= 1, "promote_at", "must be in (0, 1]")
        _require(self.window >= 1, "window", "must be >= 1 episode")
        _require(0 <= self.floor < 1, "floor", "must be in [0, 1)")
        _require(self.floor <= self.cap <= 1, "cap", "must be in [floor, 1]")


@dataclass(frozen=True)
class TrainConfig:
    """The host loop: budget, seeds, logging, evaluation, checkpoints."""

    total_steps: int = 2_000_000  # world steps summed over all parallel worlds
    seed: int = 0
    num_seeds: int = 1  # > 1 trains that many seeds at once with jax.vmap
    run_dir: str = ""  # default runs/<algo>-<timestamp>
    resume: bool = False  # continue from the latest checkpoint in run_dir
    updates_per_chunk: int = 4  # updates per jitted call between host-side logging
    eval_every: int = 200_000  # world steps between evaluations (0: only at the end)
    eval_worlds: int = 256  # held-out worlds per evaluation
    checkpoint_every: int = 200_000  # world steps between checkpoints
    keep_checkpoints: int = 3
    progress: bool = True
    tensorboard: bool = False  # needs the [tensorboard] extra
    compile_cache: str = "~/.cache/jaxnav/xla"  # persistent XLA cache; "" disables
    # env overrides (a nested mapping merged onto `env`) for the held-out evaluation, e.g.
    # train on random crossings, evaluate on circle swap: {scenario: {name: circle-swap}}
    eval_env: dict[str, Any] = field(default_factory=dict)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    # Scaling out (README "Scaling out"): the worlds are sharded over `devices` (all, or a
    # count; env.num_worlds must split evenly). Several processes (hosts) join through
    # jax.distributed: from the cluster's environment (SLURM, JAX_COORDINATOR_ADDRESS) or
    # from coordinator=HOST:PORT, num_processes and process_id. These keys describe where
    # this command runs: a resumed run takes them from its own command line.
    devices: Any = "all"  # all | N
    coordinator: str = ""  # HOST:PORT of process 0's coordinator ("" = single process)
    num_processes: int = 0  # 0: from the environment
    process_id: int = -1  # -1: from the environment

    def __post_init__(self) -> None:
        dev = str(self.devices).strip().lower()
        _require(
            dev == "all" or (dev.isdigit() and int(dev) >= 1),
            "devices",
            f"expected all or a positive device count, got {self.devices!r}",
        )
        object.__setattr__(self, "devices", dev)
        _require(self.num_processes >= 0, "num_processes", "must be >= 0 (0: from the environment)")
        _require(self.process_id >= -1, "process_id", "must be >= 0 (-1: from the environment)")
        _require(
            self.num_processes == 0 or self.process_id < self.num_processes,
            "process_id",
            f"must be below train.num_processes={self.num_processes}",
        )
        _require(self.total_steps >= 1, "total_steps", "must be >= 1")
        _require(self.num_seeds >= 1, "num_seeds", "must be >= 1")
        _require(self.updates_per_chunk >= 1, "updates_per_chunk", "must be >= 1")
        _require(self.eval_every >= 0, "eval_every", "must be >= 0")
        _require(self.eval_worlds >= 1, "eval_worlds", "must be >= 1")
        _require(self.checkpoint_every >= 1, "checkpoint_every", "must be >= 1")
        _require(self.keep_checkpoints >= 1, "keep_checkpoints", "must be >= 1")


@dataclass(frozen=True)
class OffPolicyConfig:
    """What every off-policy learner shares: the replay buffer (n-step returns, optional
    proportional prioritization), the update-to-data ratio, targets and warm-up. The
    sections ``sac``, ``dqn``, ``td3`` and ``ddpg`` extend it."""

    buffer_size: int = 300_000  # transitions (one per agent and world step)
    batch_size: int = 256
    num_steps: int = 1  # steps in every world per update
    gradient_steps: int = 1  # gradient steps per update (UTD = this / (num_steps*worlds*agents))
    warmup_steps: int = 10_000  # world steps of uniform random actions before learning
    learning_rate: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005  # Polyak averaging of the target networks (1: hard copy)
    n_step: int = 1  # n-step returns
    prioritized: bool = False  # proportional prioritized replay
    priority_alpha: float = 0.6  # P(i) ~ (|td| + eps) ** alpha
    priority_beta: float = 0.4  # importance-weight exponent, annealed to 1 over the run
    priority_eps: float = 1e-3
    normalize_obs: bool = True
    anneal_lr: bool = False  # learning rates fall linearly to 0 over the learning updates
    checkpoint_buffer: bool = False  # include the replay buffer in checkpoints

    def __post_init__(self) -> None:
        for name in ("buffer_size", "batch_size", "num_steps", "gradient_steps", "n_step"):
            _require(getattr(self, name) >= 1, name, "must be >= 1")
        _require(self.warmup_steps >= 0, "warmup_steps", "must be >= 0")
        _require(self.learning_rate > 0, "learning_rate", "must be > 0")
        _require(0 < self.gamma <= 1, "gamma", "must be in (0, 1]")
        _require(0 < self.tau <= 1, "tau", "must be in (0, 1]")
        _require(self.priority_alpha >= 0, "priority_alpha", "must be >= 0")
        _require(0 <= self.priority_beta <= 1, "priority_beta", "must be in [0, 1]")
        _require(self.priority_eps > 0, "priority_eps", "must be > 0")

    continuous_actions: typing.ClassVar[bool] = True  # False: needs env.actions=discrete*

    def check_run(self, cfg: Config, name: str) -> None:
        """Checks against the rest of the run's config (``name``: this section's key)."""
        if self.continuous_actions:
            _require(
                cfg.env.actions == "continuous",
                "env.actions",
                f"{name} needs continuous actions (use algo=dqn or algo=ppo for discrete ones)",
            )
        else:
            _require(
                cfg.env.actions != "continuous",
                "env.actions",
                f"{name} needs discrete actions (env.actions=discrete5 or discrete11)",
            )
        per_update = self.num_steps * cfg.env.num_worlds * cfg.env.num_agents
        _require(
            self.buffer_size >= per_update,
            f"{name}.buffer_size",
            f"must hold at least one update's transitions ({per_update})",
        )


@dataclass(frozen=True)
class SACConfig(OffPolicyConfig):
    """Soft actor-critic (tanh-squashed Gaussian, twin critics, on-device replay)."""

    alpha: str = "auto"  # auto (tuned on log alpha) | fixed | schedule
    init_alpha: float = 0.1
    target_entropy: float | None = None  # default -|A|
    alpha_boundaries: tuple[int, ...] = ()  # world steps where the schedule moves on
    alpha_values: tuple[float, ...] = ()  # len(boundaries) + 1 values

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(
            self.alpha in ("auto", "fixed", "schedule"), "alpha", "choose auto, fixed or schedule"
        )
        _require(self.init_alpha > 0, "init_alpha", "must be > 0")
        if self.alpha == "schedule":
            _require(
                len(self.alpha_values) == len(self.alpha_boundaries) + 1,
                "alpha_values",
                "needs one more value than alpha_boundaries",
            )
            b = self.alpha_boundaries
            _require(all(x < y for x, y in zip(b, b[1:])), "alpha_boundaries", "must be increasing")
            _require(all(v > 0 for v in self.alpha_values), "alpha_values", "must be > 0")


def _check_schedule(kind: str, start: float, end: float, steps: int, key: str) -> None:
    _require(kind in ("linear", "exponential"), f"{key}_schedule", "choose linear or exponential")
    _require(0 <= end <= start, f"{key}_end", f"must be in [0, {key}_start]")
    _require(steps >= 1, f"{key}_steps", "must be >= 1")
    _require(kind == "linear" or end > 0, f"{key}_end", "must be > 0 for an exponential schedule")


@dataclass(frozen=True)
class DQNConfig(OffPolicyConfig):
    """Deep Q-learning on a discrete action set (Huber loss, target network, n-step,
    epsilon-greedy; Double and Dueling switches). ``tau`` = 1 copies the online network
    into the target every ``target_update_every`` gradient steps (hard updates)."""

    double: bool = True  # Double DQN: the online network picks a', the target rates it
    dueling: bool = True  # value + advantage heads
    huber_delta: float = 1.0
    target_update_every: int = 1  # gradient steps between target updates
    max_grad_norm: float = 10.0
    epsilon_schedule: str = "linear"  # linear | exponential
    epsilon_start: float = 1.0
    epsilon_end: float = 0.02
    epsilon_steps: int = 50_000  # world steps over which epsilon falls (after the warm-up)

    continuous_actions: typing.ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(self.huber_delta > 0, "huber_delta", "must be > 0")
        _require(self.target_update_every >= 1, "target_update_every", "must be >= 1")
        _require(self.max_grad_norm > 0, "max_grad_norm", "must be > 0")
        _require(self.epsilon_start <= 1, "epsilon_start", "must be in [0, 1]")
        _check_schedule(
            self.epsilon_schedule,
            self.epsilon_start,
            self.epsilon_end,
            self.epsilon_steps,
            "epsilon",
        )


@dataclass(frozen=True)
class TD3Config(OffPolicyConfig):
    """Twin delayed DDPG: twin critics, target policy smoothing, delayed actor updates,
    Gaussian (or Ornstein-Uhlenbeck) exploration noise on a schedule."""

    twin: bool = True  # two critics, the target takes their minimum
    policy_delay: int = 2  # gradient steps per actor (and target) update
    target_noise: float = 0.2  # std of the target policy smoothing noise (0: none)
    target_noise_clip: float = 0.5
    noise: str = "gaussian"  # gaussian | ou (Ornstein-Uhlenbeck)
    noise_scale: float = 0.3  # exploration noise std at the start
    noise_end: float = 0.05  # ... and after noise_steps (noise_schedule)
    noise_schedule: str = "linear"  # linear | exponential
    noise_steps: int = 200_000  # world steps over which the noise falls
    noise_decay: float | None = None  # if set: std = noise_scale * noise_decay ** world_step
    ou_theta: float = 0.15  # OU mean reversion per step
    actor_learning_rate: float | None = None  # default learning_rate

    def __post_init__(self) -> None:
        super().__post_init__()
        _require(self.policy_delay >= 1, "policy_delay", "must be >= 1")
        _require(self.target_noise >= 0, "target_noise", "must be >= 0")
        _require(self.target_noise_clip >= 0, "target_noise_clip", "must be >= 0")
        _require(self.noise in ("gaussian", "ou"), "noise", "choose gaussian or ou")
        _require(self.noise_scale >= 0, "noise_scale", "must be >= 0")
        _check_schedule(
            self.noise_schedule, self.noise_scale, self.noise_end, self.noise_steps, "noise"
        )
        _require(
            self.noise_decay is None or 0 < self.noise_decay <= 1,
            "noise_decay",
            "must be in (0, 1]",
        )
        _require(0 < self.ou_theta <= 1, "ou_theta", "must be in (0, 1]")
        _require(
            self.actor_learning_rate is None or self.actor_learning_rate > 0,
            "actor_learning_rate",
            "must be > 0",
        )


@dataclass(frozen=True)
class DDPGConfig(TD3Config):
    """DDPG: TD3 with one critic, no target smoothing and no delay; Gaussian exploration
    noise decaying per world step (``noise_scale * noise_decay ** step``), or
    Ornstein-Uhlenbeck noise (``noise=ou``)."""

    twin: bool = False
    policy_delay: int = 1
    target_noise: float = 0.0
    noise_scale: float = 0.3
    noise_decay: float | None = 0.99999


@dataclass(frozen=True)
class Config:
    """A whole run: the environment and how to learn in it."""

    algo: str = "ppo"
    env: EnvConfig = field(default_factory=EnvConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    sac: SACConfig = field(default_factory=SACConfig)
    dqn: DQNConfig = field(default_factory=DQNConfig)
    td3: TD3Config = field(default_factory=TD3Config)
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        from jaxnav.algorithms import LEARNERS  # the registry (imports no learner module)

        _require(self.algo in LEARNERS, "algo", f"choose from {list(LEARNERS)}")
        _require(
            self.network.neighbors == "flat" or self.env.observation.num_neighbors > 0,
            "network.neighbors",
            f"{self.network.neighbors} encodes neighbour slots: set "
            "env.observation.num_neighbors >= 1 (or network.neighbors=flat)",
        )
        self.eval_env_config()  # fail at load time, naming train.eval_env.<key>
        cur, mix = self.train.curriculum, self.env.scenario.mix
        if cur.mode != "none":
            _require(
                len(mix) >= 2,
                "train.curriculum.mode",
                f"{cur.mode} needs env.scenario.mix with >= 2 entries (or mode: none)",
            )
            _require(
                self.env.scenario.bank_size == 0,
                "env.scenario.bank_size",
                "a bank fixes the worlds, so a curriculum cannot move their mix: set it to 0",
            )
            _require(
                cur.floor * len(mix) <= 1,
                "train.curriculum.floor",
                f"floor * entries must be <= 1 (at most {1 / len(mix):.3g} for {len(mix)})",
            )
            _require(
                cur.cap * len(mix) >= 1,
                "train.curriculum.cap",
                f"cap * entries must be >= 1 (at least {1 / len(mix):.3g} for {len(mix)})",
            )
        section = getattr(self, self.algo, None)
        if hasattr(section, "check_run"):  # a learner's checks against the whole run
            section.check_run(self, self.algo)

    def eval_env_config(self) -> EnvConfig:
        """The env of held-out evaluation: ``env`` with ``train.eval_env`` merged in."""
        if not self.train.eval_env:
            return self.env

        def merge(base: dict, over: dict) -> dict:
            out = dict(base)
            for k, v in over.items():
                both = isinstance(v, dict) and isinstance(base.get(k), dict)
                out[k] = merge(base[k], v) if both and k != "randomize" else v
            return out

        return from_dict(EnvConfig, merge(to_dict(self.env), self.train.eval_env), "train.eval_env")


# ---------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------


def resolve_config_path(path: str | Path) -> Path:
    """A path as given if it exists, else the shipped config of that (bare) name."""
    p = Path(path)
    if p.exists():
        return p
    for candidate in (CONFIG_DIR / p.name, CONFIG_DIR / f"{p.name}.yaml"):
        if candidate.exists():
            return candidate
    shipped = ", ".join(sorted(f.name for f in CONFIG_DIR.glob("*.yaml")))
    raise ConfigError("config", f"no such file {str(path)!r} (shipped configs: {shipped})")


def load_config(
    path: str | Path | typing.Mapping[str, Any] | None = None,
    overrides: typing.Sequence[str] = (),
    cls: type = Config,
) -> Any:
    """Load a config from YAML plus ``section.key=value`` overrides.

    Args:
        path: a YAML file, the bare name of a shipped config (``"ppo.yaml"``) or a
            mapping of the same sections; ``None`` starts from the defaults.
        overrides: dotted assignments such as ``"env.lidar.num_beams=64"``; values are
            parsed as YAML (``[0.2, 0.8]``, ``true``, ``1e-3``).
        cls: the root dataclass.

    Raises:
        ConfigError: naming the dotted key of the first bad value.
    """
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    data: dict[str, Any] = {}
    if isinstance(path, typing.Mapping):  # an already-loaded config
        data = dict(path)
    elif path is not None:
        file = resolve_config_path(path)
        try:
            loaded = OmegaConf.to_container(OmegaConf.load(file), resolve=True)
        except (OmegaConfBaseException, OSError, ValueError) as e:
            raise ConfigError("config", f"cannot read {file}: {e}".splitlines()[0]) from None
        if loaded is not None and not isinstance(loaded, dict):
            raise ConfigError("config", f"{file} must hold a mapping at the top level")
        data = loaded or {}
    merged = OmegaConf.create(data)
    for ov in overrides:
        if "=" not in ov or not ov.split("=", 1)[0].strip():
            raise ConfigError(ov, "an override must look like section.key=value")
        try:
            merged = OmegaConf.merge(merged, OmegaConf.from_dotlist([ov]))
        except OmegaConfBaseException as e:
            key = ov.split("=", 1)[0]
            raise ConfigError(key, f"cannot apply override: {e}".splitlines()[0]) from None
    return from_dict(cls, OmegaConf.to_container(merged, resolve=True))


def from_dict(cls: type, data: Any, prefix: str = "") -> Any:
    """Build dataclass ``cls`` from plain data, checking keys and types recursively."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(prefix, f"expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            where = f"{prefix}.{key}" if prefix else str(key)
            raise ConfigError(where, f"unknown key (known: {', '.join(sorted(names))})")
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _convert(hints[name], value, f"{prefix}.{name}" if prefix else name)
    try:
        return cls(**kwargs)
    except ConfigError as e:
        raise e.prefixed(prefix) from None


def _convert(tp: Any, value: Any, key: str) -> Any:
    if tp is Any:  # checked later by whoever reads it (e.g. Config.eval_env_config)
        return value
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, key)
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _convert(inner, value, key)
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(key, f"expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise ConfigError(key, f"expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ConfigError(key, f"expected a finite number, got {value!r}")
            return float(value)
        raise ConfigError(key, f"expected a number, got {value!r}")
    if tp is str:
        if value is None:  # `key=` on the command line: the empty string
            return ""
        if isinstance(value, str):
            return value
        raise ConfigError(key, f"expected a string, got {value!r}")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            if len(args) == 2 and args[0] is args[1]:  # a scalar range means lo = hi
                value = [value, value]
            else:
                raise ConfigError(key, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(key, f"expected {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(key, f"expected a mapping, got {value!r}")
        return {str(k): _convert(args[1], v, f"{key}.{k}") for k, v in value.items()}
    raise TypeError(f"unsupported config type {tp} at {key}")  # a bug in a dataclass


def to_dict(cfg: Any) -> dict[str, Any]:
    """Plain, YAML-friendly data (tuples become lists)."""

    def plain(x: Any) -> Any:
        if isinstance(x, (tuple, list)):
            return [plain(v) for v in x]
        if isinstance(x, dict):
            return {k: plain(v) for k, v in x.items()}
        return x

    return plain(dataclasses.asdict(cfg))


def save_config(cfg: Any, path: str | Path) -> None:
    """Write the fully resolved config as YAML."""
    from omegaconf import OmegaConf

    Path(path).write_text(OmegaConf.to_yaml(OmegaConf.create(to_dict(cfg))))
