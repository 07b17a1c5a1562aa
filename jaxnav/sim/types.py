"""The simulator's pytrees: what a world is, what changes each step, what can be randomized.

Shapes use S padded wall segments, C padded pillars, K padded boxes, N agents, M
pedestrians, B lidar beams, F stacked frames. Units are metres, radians, seconds. Every
padded entry has a mask; a masked entry is never hit by a ray and never collides.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class World:
    """Static geometry of one world.

    Attributes:
        segments: (S, 4) wall segments ``x0, y0, x1, y1``.
        segment_mask: (S,) bool, True for real segments.
        circles: (C, 3) pillars ``cx, cy, r``.
        circle_mask: (C,) bool.
        bounds: (4,) arena ``xmin, ymin, xmax, ymax``; leaving it is a collision.
        boxes: (K, 4) solid axis-aligned blocks ``xmin, ymin, xmax, ymax`` (grid cells,
            shelves); a ray meets a box's boundary as it would its 4 edges as walls, at
            about a quarter of the cost. Empty by default.
        box_mask: (K,) bool.
        grid: () int32, the occupancy grid of ``EnvParams.grids`` this world stands in
            (a map world: its cells are obstacles too), -1 for none.
        entry: () int32, the ``env.scenario.mix`` entry that made this world, -1 for none.
    """

    segments: jax.Array
    segment_mask: jax.Array
    circles: jax.Array
    circle_mask: jax.Array
    bounds: jax.Array
    boxes: jax.Array = struct.field(default_factory=lambda: jnp.zeros((0, 4), jnp.float32))
    box_mask: jax.Array = struct.field(default_factory=lambda: jnp.zeros((0,), bool))
    grid: jax.Array = struct.field(default_factory=lambda: jnp.int32(-1))
    entry: jax.Array = struct.field(default_factory=lambda: jnp.int32(-1))


@struct.dataclass
class Agents:
    """The robots of one world (all driven by the policy).

    Attributes:
        pos: (N, 2) centre position.
        theta: (N,) heading.
        vel: (N, 2) current velocity command: ``(v, omega)`` for differential drive
            (m/s, rad/s), body-frame ``(vx, vy)`` for holonomic robots (m/s).
        radius: (N,) disc radius.
        max_v: (N,) top (preferred) speed, drawn per agent.
        goal: (N, 2) goal position.
        done: (N,) bool, finished (goal or collision); a done agent is frozen in place
            and stays an obstacle for the others.
        success: (N,) bool, reached its goal.
        collision: (N,) int32 collision kind (``jaxnav.sim.collision.KIND_*``), 0 if none.
        lidar_offset: (N,) lidar mounting offset (rad) and range_scale (N,) range drift of
            each robot's sensor, drawn at reset (0 and 1 for a perfect sensor).
        present: (N,) bool, the slot holds a robot in this world (``env.agents_range``);
            an absent one is done from the start and, unlike a finished robot, invisible:
            no lidar return, no collision, no neighbour slot.
    """

    pos: jax.Array
    theta: jax.Array
    vel: jax.Array
    radius: jax.Array
    max_v: jax.Array
    goal: jax.Array
    done: jax.Array
    success: jax.Array
    collision: jax.Array
    lidar_offset: jax.Array
    range_scale: jax.Array
    present: jax.Array


@struct.dataclass
class Pedestrians:
    """Moving discs not driven by the policy (padded to M, masked).

    Attributes:
        pos: (M, 2). vel: (M, 2) world-frame velocity. radius: (M,). mask: (M,) bool.
        waypoints: (M, K, 2) loop of targets (K = 0 unless the motion is ``waypoints``).
        wp_index: (M,) int32 current target. speed: (M,) m/s along the loop.
    """

    pos: jax.Array
    vel: jax.Array
    radius: jax.Array
    mask: jax.Array
    waypoints: jax.Array
    wp_index: jax.Array
    speed: jax.Array


@struct.dataclass
class EnvState:
    """Everything that changes during an episode of one world.

    Attributes:
        world, agents, peds: see above.
        time: () int32 steps taken in this episode.
        prev_action: (N, 2) last normalized command (continuous actions in [-1, 1];
            discrete actions as their table entry).
        scans: (N, F, B) the last F lidar scans in metres, oldest first.
        goal_field: (N, G, G) m, each robot's geodesic distance field to its goal
            (:mod:`jaxnav.sim.geodesic`), G = 0 unless the ``geodesic`` reward term is on.
    """

    world: World
    agents: Agents
    peds: Pedestrians
    time: jax.Array
    prev_action: jax.Array
    scans: jax.Array
    goal_field: jax.Array = struct.field(default_factory=lambda: jnp.zeros((0, 0, 0)))


@struct.dataclass
class RobotParams:
    """Kinematic limits (config ``env.robot`` over the dynamics preset). Ranges are drawn
    per agent at reset."""

    radius: jax.Array  # (2,) m
    max_v: jax.Array  # (2,) m/s, top (preferred) speed
    min_v: jax.Array  # m/s, lowest linear speed (< 0 allows reversing)
    max_w: jax.Array  # rad/s
    max_acc_v: jax.Array  # m/s^2
    max_acc_w: jax.Array  # rad/s^2


@struct.dataclass
class LidarParams:
    """The planar lidar (config ``env.lidar``)."""

    fov: jax.Array  # rad
    max_range: jax.Array  # m
    min_range: jax.Array  # m


@struct.dataclass
class SensorParams:
    """Sensor and actuator realism (config ``env.sensors``); ranges drawn at reset."""

    range_noise: jax.Array  # (2,) a (m), b: noise std = a + b * range
    range_scale: jax.Array  # (2,) range drift, drawn per robot
    angle_offset: jax.Array  # (2,) rad, lidar mounting offset, drawn per robot
    dropout: jax.Array  # probability of a beam without return
    obs_delay: jax.Array  # (2,) int32 steps, drawn per world
    act_delay: jax.Array  # (2,) int32 steps, drawn per world
    odom_noise: jax.Array


@struct.dataclass
class RewardParams:
    """Reward weights (config ``env.reward``)."""

    weights: jax.Array  # (T,) in jaxnav.sim.reward.TERMS order
    proximity_threshold: jax.Array  # m
    approach_radius: jax.Array  # m


@struct.dataclass
class ScenarioParams:
    """The numbers world generators draw from (config ``env.scenario``)."""

    arena: jax.Array  # (2,) width, height m
    num_circles: jax.Array  # (2,) int32
    num_walls: jax.Array  # (2,) int32
    circle_radius: jax.Array  # (2,) m
    wall_length: jax.Array  # (2,) m
    clearance: jax.Array  # m
    min_goal_distance: jax.Array  # m
    swap_radius: jax.Array  # m
    num_pedestrians: jax.Array  # (2,) int32 drawn per world
    pedestrian_speed: jax.Array  # (2,) m/s
    pedestrian_radius: jax.Array  # (2,) m
    failure_weight: jax.Array  # a failure-bank case's weight against a fresh world
    # () int32 robots present in the world being generated (the first num_present
    # slots); the env sets it per world from env.agents_range, else num_agents
    num_present: jax.Array


@struct.dataclass
class SafetyParams:
    """The simulator's safety stop (config ``env.safety``)."""

    stop_distance: jax.Array  # m
    front_arc: jax.Array  # rad, half-width
    penalty: jax.Array  # reward per intervention


@struct.dataclass
class EnvParams:
    """Numbers a step depends on; vmap over a batch of these for domain randomization.

    Grouped like the config's ``env`` sections (``params.robot.max_w`` is
    ``env.robot.max_w``); built from a config by :func:`jaxnav.sim.params.env_params`.
    Ranges are ``(2,)`` arrays ``[lo, hi]`` drawn uniformly per agent or world at reset.
    """

    dt: jax.Array  # s
    max_steps: jax.Array  # int32
    goal_tolerance: jax.Array  # m
    robot: RobotParams
    lidar: LidarParams
    sensors: SensorParams
    reward: RewardParams
    scenario: ScenarioParams
    safety: SafetyParams
    bank: tuple | None = None  # (World, Agents, Pedestrians) with a leading bank axis
    ped_track: tuple | None = None  # replayed pedestrians: times (M, T) s, xy (M, T, 2) m
    failures: tuple | None = None  # (World, Agents, Pedestrians) failed cases, leading axis
    grids: Any = None  # jaxnav.sim.grid.GridMaps of map worlds, shared by every world
    mix: Any = None  # jaxnav.scenarios.mixture.MixtureParams of env.scenario.mix
