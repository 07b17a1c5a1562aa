"""One control step of a policy on the robot: scan + pose + velocity + goal -> command.

The ROS nodes and ``python -m jaxnav.bag replay`` all step a :class:`PolicyRunner`, so a
command replayed from a bag is the command the node would have sent (NumPy only).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from jaxnav.deploy.observation import ObservationBuilder
from jaxnav.deploy.policy import Policy
from jaxnav.deploy.shield import shield


@dataclasses.dataclass(frozen=True)
class Command:
    v: float  # m/s (body vx for holonomic robots)
    w: float  # rad/s (body vy for holonomic robots)
    at_goal: bool  # within the goal tolerance: the command is zero
    reason: str  # the shield's note, "" when it changed nothing


class PolicyRunner:
    """A loaded policy, its observation state (frame stack, previous action) and the
    shield, stepped once per control tick. Call :meth:`reset` when a new goal comes."""

    def __init__(self, policy: Policy, stop_distance: float = 0.2, goal_tolerance: float = 0.2):
        self.policy = policy
        self.builder = ObservationBuilder(policy.meta)
        self.stop_distance = float(stop_distance)
        self.goal_tolerance = float(goal_tolerance)
        self.dt = float(policy.meta["action"]["dt"])

    def reset(self) -> None:
        self.builder.reset()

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
                odometry frame) for a policy that observes neighbours; None: none seen.
        """
        goal = self.builder.goal_in_robot_frame(pose_xy_yaw, goal_xy)
        if math.hypot(*goal) < self.goal_tolerance:
            return Command(0.0, 0.0, True, "")
        slots = None
        if others is not None:
            slots = self.builder.neighbors_from_tracks(pose_xy_yaw, velocity, others)
        obs = self.builder.build(scan_m, goal, velocity, slots)
        v, w = self.policy.command(obs)
        self.builder.record_action(self.policy.raw_action(obs))
        r = self.policy.meta["robot"]
        res = shield(
            float(v),
            float(w),
            scan_m,
            self.builder.beam_angles,
            r["min_v"],
            r["max_v"][1],
            r["max_w"],
            stop_distance=self.stop_distance,
        )
        return Command(res.v, res.w, False, res.reason)


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rad) of a ROS quaternion (rotation about z; roll and pitch ignored)."""
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
