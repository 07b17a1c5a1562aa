"""One control step of a policy on the robot: scan + pose + velocity + goal -> command.

The ROS nodes and ``python -m jaxnav.bag replay`` all step a :class:`PolicyRunner`, so a
command replayed from a bag is the command the node would have sent (NumPy only).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from jaxnav.deploy.dodge import DodgeSpec, dodge
from jaxnav.deploy.observation import ObservationBuilder
from jaxnav.deploy.policy import Policy
from jaxnav.deploy.route import (
    RouteSpec,
    carrot,
    densify,
    pursuit_spec,
    rotate_in_place,
    turns_in_place,
)
from jaxnav.deploy.shield import shield

# where PolicyRunner's acceleration limit starts each tick (nav2's velocity smoother
# calls the same choice CLOSED_LOOP / OPEN_LOOP feedback)
LIMIT_FROM = ("odometry", "command")
# a plan is followed only while it ends this close (m) to the goal: a plan left over
# from an earlier goal is ignored until its successor comes
PLAN_GOAL_TOLERANCE = 0.5


@dataclasses.dataclass(frozen=True)
class Command:
    v: float  # m/s (body vx for holonomic robots)
    w: float  # rad/s (body vy for holonomic robots)
    at_goal: bool  # within the goal tolerance: the command is zero
    reason: str  # the shield's note, "" when it changed nothing
    stopped: bool = False  # the shield cut forward motion (an obstacle ahead)


def limit_acceleration(
    command: Sequence[float],
    velocity: Sequence[float],
    kinematics: str,
    dt: float,
    max_acc_v: float,
    max_acc_w: float,
) -> tuple[float, float]:
    """The command held to the velocity reachable in ``dt`` s from the measured
    ``velocity`` (as :func:`jaxnav.sim.dynamics.limit_acceleration` steps the robot):
    diff drive clips v by ``max_acc_v * dt`` (m/s) and omega by ``max_acc_w * dt``
    (rad/s); holonomic clips the change of body (vx, vy) to norm ``max_acc_v * dt``."""
    dv, dw = command[0] - velocity[0], command[1] - velocity[1]
    if kinematics == "diff":
        dv = min(max(dv, -max_acc_v * dt), max_acc_v * dt)
        dw = min(max(dw, -max_acc_w * dt), max_acc_w * dt)
    else:
        n = math.hypot(dv, dw)
        scale = min(1.0, max_acc_v * dt / n) if n > 0 else 1.0
        dv, dw = dv * scale, dw * scale
    return velocity[0] + dv, velocity[1] + dw


class PolicyRunner:
    """A loaded policy, its observation state (frame stack, previous action) and the
    shield, stepped once per control tick. Call :meth:`reset` when a new goal comes.

    A policy exported with the dynamics' acceleration limits (``robot.max_acc_v`` and
    ``max_acc_w`` in policy.json) has each command rate-limited from the measured
    velocity, so the base never gets a step the simulator could not have made (a trained
    policy's turn rate can flip sign from tick to tick); the shield's stop and the zero
    command at the goal are not limited. ``limit_from="odometry"`` (default) starts the
    limit from the measured velocity, as the simulator's from its own: on a base whose
    odometry lags its commands, that accelerates slower than in training.
    ``limit_from="command"`` starts it from the last command sent instead (the measured
    velocity on the first tick after :meth:`reset`), so the commands ramp at the trained
    rate whatever the odometry says. ``limit_acceleration=False`` sends the policy's
    commands as they are. ``radius`` (m) and ``max_v`` (m/s) are this robot's: what its
    observation states and what its holonomic commands are scaled by (default: the top
    of policy.json's ranges, as the ROS nodes run).

    ``route`` (a :class:`~jaxnav.deploy.route.RouteSpec`) makes it a local planner: given
    a global plan (:meth:`set_plan`, e.g. a Nav2 / move_base path), the policy steers to
    the carrot on it (:mod:`jaxnav.deploy.route`) instead of the goal itself, as
    ``python -m jaxnav.eval ... route=astar`` evaluates it. The default, ``"policy"``, is
    policy.json's ``route`` section (no route without one); None: no route.

    ``dodge`` (a :class:`~jaxnav.deploy.dodge.DodgeSpec`; diff drive with continuous
    actions) passes each command through the predictive dodge
    (:mod:`jaxnav.deploy.dodge`) whenever :meth:`step` is given tracked ``others``: a
    command that, held, would meet one of them is replaced, as ``python -m jaxnav.eval
    ... dodge=on`` evaluates it with perfect tracks. None (the default): no dodge.
    """

    def __init__(
        self,
        policy: Policy,
        stop_distance: float = 0.2,
        goal_tolerance: float = 0.2,
        limit_acceleration: bool = True,
        limit_from: str = "odometry",
        radius: float | None = None,
        max_v: float | None = None,
        route: RouteSpec | str | None = "policy",
        dodge: DodgeSpec | None = None,
    ) -> None:
        if limit_from not in LIMIT_FROM:
            raise ValueError(
                f"limit_from: {limit_from!r} is not one of {', '.join(LIMIT_FROM)} (odometry: "
                "from the measured velocity; command: from the last command sent)"
            )
        self.policy = policy
        self.limit_from = limit_from
        self._sent: tuple[float, float] | None = None  # the last command, since reset
        r = policy.meta["robot"]
        # exports before the limits were recorded have none: their commands go as they are
        self.acc = (
            (float(r["max_acc_v"]), float(r["max_acc_w"]))
            if limit_acceleration and None not in (r.get("max_acc_v"), r.get("max_acc_w"))
            else None
        )
        self.builder = ObservationBuilder(policy.meta, radius, max_v)
        self.stop_distance = float(stop_distance)
        self.goal_tolerance = float(goal_tolerance)
        self.dt = float(policy.meta["action"]["dt"])
        self.kinematics = str(policy.meta["action"]["kinematics"])  # "diff" or "holonomic"
        if isinstance(route, str):
            if route != "policy":
                raise ValueError(f"route: expected a RouteSpec, 'policy' or None, got {route!r}")
            route = policy.route
        if route is not None and self.builder.hide_cone > 0:
            raise ValueError(
                "route: this policy hides the returns beyond its goal, which would hide "
                "them beyond the carrot; run it without a route"
            )
        self.route = route
        # turning in place towards the carrot (route.rotate): continuous diff drive only,
        # at the a0 of 0 m/s (command_of's affine map inverted, as sim's speed_to_action)
        self._turns = turns_in_place(route, self.kinematics, not self.policy.discrete)
        # the pursuit arc to a carrot whose way is clear (route.pursue)
        self._pursuit = pursuit_spec(route, self.kinematics, not self.policy.discrete)
        min_v = float(r["min_v"])
        self._stop = 2.0 * (0.0 - min_v) / max(self.builder.max_v - min_v, 1e-9) - 1.0
        self._plan: np.ndarray | None = None  # (P, 2) odometry frame, steps <= spacing
        if dodge is not None and (self.kinematics != "diff" or self.policy.discrete):
            raise ValueError(
                "dodge: plans (v, omega) sequences, for a diff-drive policy with continuous "
                "actions; run this one without it"
            )
        self.dodge = dodge

    def set_plan(self, path_xy: np.ndarray | None) -> None:
        """Follow the plan ``path_xy`` (K, 2) m, start to goal, in the odometry frame
        (points inserted where it steps farther than ``route.spacing`` m); None or an
        empty path: steer to the goal itself. Needs a ``route``."""
        if self.route is None:
            raise ValueError("set_plan: this runner has no route (PolicyRunner(route=...))")
        path = None if path_xy is None else np.asarray(path_xy, np.float64).reshape(-1, 2)
        self._plan = None if path is None or len(path) == 0 else densify(path, self.route.spacing)

    def reset(self) -> None:
        self.builder.reset()
        self._sent = None

    def scan(self, ranges, angle_min, angle_increment, range_min, range_max) -> np.ndarray:
        """A LaserScan's fields -> the policy's beams (B,) m."""
        return self.builder.scan_from_laserscan(
            ranges, angle_min, angle_increment, range_min, range_max
        )

    def step(
        self,
        scan_m: np.ndarray,
        pose_xy_yaw: Sequence[float],
        velocity: Sequence[float],
        goal_xy: Sequence[float],
        others: np.ndarray | None = None,
    ) -> Command:
        """The command for one tick.

        Args:
            scan_m: (B,) policy beams (m), from :meth:`scan`.
            pose_xy_yaw: odometry pose (m, m, rad) in the goal's frame.
            velocity: measured (v m/s, omega rad/s), or body (vx, vy) m/s (holonomic).
            goal_xy: goal (m) in the odometry frame.
            others: (M, 5) tracked robots or people (x, y, vx, vy, radius in the
                odometry frame) for a policy that observes neighbours, or (M, 6) with a
                6th column 1 for a person and 0 for a robot (used by a policy trained
                with ``neighbor_kind``); None: none seen.
        """
        goal = self.builder.goal_in_robot_frame(pose_xy_yaw, goal_xy)
        if math.hypot(*goal) < self.goal_tolerance:
            self._sent = (0.0, 0.0)
            return Command(0.0, 0.0, True, "")
        slots = None
        if others is not None:
            slots = self.builder.neighbors_from_tracks(pose_xy_yaw, velocity, others)
        target = self._target(scan_m, pose_xy_yaw, goal_xy, goal)
        obs = self.builder.build(scan_m, target, velocity, slots)
        action = self.policy.act(obs)
        if target is not goal and self._pursuit is not None:  # following a plan
            action = self.policy.pursued(obs[None], action[None], self._pursuit)[0]
        if target is not goal and self._turns:  # following a plan: turn first, if far off
            bearing = np.asarray([math.atan2(target[1], target[0])])
            action = rotate_in_place(action[None], bearing, self.route.rotate, self._stop)[0]
        v, w = (float(x) for x in self.policy.command_of(action, self.builder.max_v))
        self.builder.record_action(action)
        dodged = False
        if self.dodge is not None and others is not None and len(others):
            (v, w), dodged = self._dodge((v, w), scan_m, pose_xy_yaw, velocity, goal, others)
        if self.acc is not None:
            start = velocity
            if self.limit_from == "command" and self._sent is not None:
                start = self._sent
            v, w = limit_acceleration((v, w), start, self.kinematics, self.dt, *self.acc)
        r = self.policy.meta["robot"]
        res = shield(
            v,
            w,
            scan_m,
            self.builder.beam_angles,
            r["min_v"],
            r["max_v"][1],
            r["max_w"],
            stop_distance=self.stop_distance,
        )
        self._sent = (res.v, res.w)
        reason = res.reason or ("dodge: a tracked disc ahead" if dodged else "")
        return Command(res.v, res.w, False, reason, res.stopped)

    def _dodge(self, vw, scan_m, pose_xy_yaw, velocity, goal, others) -> tuple:
        """``vw`` through the dodge, with ``others`` (M, 5+) odometry-frame tracks turned
        into the robot frame: ((v, omega), replaced)."""
        x, y, yaw = (float(p) for p in pose_xy_yaw)
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, s], [-s, c]])  # odometry frame -> robot frame
        tr = np.asarray(others, np.float64)[:, :5]
        discs = np.concatenate([(tr[:, :2] - (x, y)) @ rot.T, tr[:, 2:4] @ rot.T, tr[:, 4:5]], 1)
        b, r = self.builder, self.policy.meta["robot"]
        scan = np.asarray(scan_m, np.float64)
        points = scan[:, None] * np.stack([np.cos(b.beam_angles), np.sin(b.beam_angles)], -1)
        acc = self.acc or (math.inf, math.inf)
        limits = (float(r["min_v"]), float(r["max_w"]), *acc, self.dt)
        out, replaced = dodge(
            np.asarray([vw]),
            np.asarray([velocity[:2]], np.float64),
            np.asarray([goal], np.float64),
            points[None],
            (scan < b.max_range)[None],
            discs[None],
            np.ones((1, len(discs)), bool),
            np.asarray([b.radius]),
            np.asarray([b.max_v]),
            limits,
            self.goal_tolerance,
            self.dodge,
        )
        return (float(out[0, 0]), float(out[0, 1])), bool(replaced[0])

    def _target(self, scan_m, pose_xy_yaw, goal_xy, goal: np.ndarray) -> np.ndarray:
        """The goal (robot frame, m) the policy is shown: ``goal`` itself, or with a plan
        that ends at it the carrot's direction at the way left through the carrot."""
        plan = self._plan
        if plan is None or math.dist(plan[-1], goal_xy) > PLAN_GOAL_TOLERANCE:
            return goal
        b = self.builder
        scan = np.clip(np.asarray(scan_m, np.float64), b.min_range, b.max_range)
        point, beyond = carrot(
            plan[None],
            np.ones((1, len(plan)), bool),
            np.asarray(pose_xy_yaw[:2], np.float64)[None],
            np.asarray([pose_xy_yaw[2]], np.float64),
            scan[None],
            np.asarray(b.beam_angles, np.float64),
            np.asarray([b.radius + self.route.scan_margin]),
            self.route.lookahead,
            deviation=self.route.deviation,
        )
        rel = b.goal_in_robot_frame(pose_xy_yaw, point[0])
        d = math.hypot(*rel)
        way = d + float(beyond[0])  # the way left to the goal, through the carrot
        # a carrot under the robot reads straight ahead, as atan2(0, 0) does in evaluation
        return rel * (way / d) if d > 1e-9 else np.array([way, 0.0])


def velocity_from_twist(
    kinematics: str, linear_x: float, linear_y: float, angular_z: float
) -> tuple[float, float]:
    """A measured body twist (m/s, m/s, rad/s; an Odometry's ``twist.twist``) -> the
    policy's velocity pair: (v m/s, omega rad/s) for diff drive, body (vx, vy) m/s for
    holonomic robots (which do not turn)."""
    if kinematics == "diff":
        return float(linear_x), float(angular_z)
    return float(linear_x), float(linear_y)


def twist_from_command(kinematics: str, v: float, w: float) -> tuple[float, float, float]:
    """A command pair (:class:`Command`'s ``v``, ``w``), or a velocity pair of the same
    form, -> the twist (linear.x m/s, linear.y m/s, angular.z rad/s) for ``kinematics``
    ("diff" or "holonomic"); the inverse of :func:`velocity_from_twist`."""
    if kinematics == "diff":
        return float(v), 0.0, float(w)
    return float(v), float(w), 0.0


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rad) of a ROS quaternion (rotation about z; roll and pitch ignored)."""
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
