"""Robot-side inputs -> the policy's observation (NumPy only).

* :func:`scan_readings`: a LaserScan's readings as angles and metres (REP 117 values
  decoded); the safety monitor's input.
* :func:`resample_scan`: a ROS ``sensor_msgs/LaserScan``-shaped scan (any beam count,
  start angle and increment, negative increments included; REP 117 special values)
  onto the policy's beams, keeping the minimum range per beam sector.
* :class:`ObservationBuilder`: assembles the full observation (lidar frames, goal,
  velocity, previous action, own size, neighbours) in the layout ``policy.json`` names,
  keeping the frame-stack and previous-action state between calls, and hides the
  returns beyond the goal where the policy was trained so
  (``observation.hide_beyond_goal``; the ONNX graph takes the built observation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from jaxnav.deploy.neighbors import NEIGHBOR_FEATURES, neighbor_slots


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped to [-pi, pi) (NumPy or jax arrays)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def scan_readings(
    ranges: Sequence[float] | np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
) -> tuple[np.ndarray, np.ndarray]:
    """A LaserScan's readings as (angles (R,) rad wrapped to [-pi, pi), metres (R,)).

    REP 117: ``+inf`` and values above ``range_max`` (no return) become ``inf``; ``-inf``
    (an object closer than ``range_min``) becomes 0; NaN, 0 and other finite values below
    ``range_min`` are invalid and become NaN (many drivers report 0 for "no data").
    """
    r = np.asarray(ranges, np.float64)
    ang = wrap_angle(angle_min + angle_increment * np.arange(r.shape[0]))
    valid = ~np.isnan(r) & (np.isinf(r) | (r >= max(range_min, 1e-9)))
    m = np.where(np.isposinf(r) | (r > range_max), np.inf, r)
    m = np.where(np.isneginf(r), 0.0, m)
    return ang, np.where(valid, m, np.nan)


def resample_scan(
    ranges: Sequence[float] | np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    beam_angles: np.ndarray,
    full_circle: bool,
    max_range: float,
) -> np.ndarray:
    """Minimum valid range per policy beam sector, in metres, (B,).

    Readings follow REP 117: ``+inf`` means no return within range (free up to
    ``max_range``), ``-inf`` an object closer than ``range_min`` (reported as 0), NaN an
    erroneous reading (ignored); 0 and other finite values below ``range_min`` are
    invalid (ignored, as many drivers report 0 for "no data"); values above
    ``range_max`` mean free space. A sector without any valid reading reports
    ``max_range``. Sensor angles are in the robot frame (a scan frame rotated from
    the base frame must be corrected by the caller).

    Args:
        ranges: (R,) raw ranges. angle_min, angle_increment: rad (the increment may be
            negative, e.g. clockwise scanners). range_min, range_max: the sensor's limits.
        beam_angles: (B,) the policy's beam angles (rad, robot frame), evenly spaced.
        full_circle: the policy's beams cover 360 degrees (sectors wrap around).
        max_range: the policy's range limit (m).
    """
    ang, metres = scan_readings(ranges, angle_min, angle_increment, range_min, range_max)
    valid = ~np.isnan(metres)
    val = np.minimum(np.nan_to_num(metres, nan=max_range), max_range)
    b = beam_angles.shape[0]
    # beam k owns the half-open sector [angle_k - inc/2, angle_k + inc/2)
    if b == 1:
        k = np.zeros(ang.shape, np.int64)
        if not full_circle:
            valid &= np.abs(wrap_angle(ang - beam_angles[0])) <= math.pi / 2
    elif full_circle:
        inc = beam_angles[1] - beam_angles[0]
        k = np.floor((ang - beam_angles[0] + inc / 2) % (2 * math.pi) / inc).astype(np.int64) % b
    else:
        inc = beam_angles[1] - beam_angles[0]
        k = np.floor((wrap_angle(ang - beam_angles[0] + math.pi) - math.pi + inc / 2) / inc).astype(
            np.int64
        )
        valid &= (k >= 0) & (k < b)
        k = np.clip(k, 0, b - 1)
    out = np.full(b, np.inf)
    np.minimum.at(out, k[valid], np.minimum(val[valid], max_range))
    return np.where(np.isinf(out), max_range, out).astype(np.float32)


class ObservationBuilder:
    """Builds observations for one robot in the layout of a loaded policy.

    Keeps the last ``frame_stack`` scans and the previous action between calls; call
    :meth:`reset` at the start of each run.
    """

    def __init__(self, meta: dict, radius: float | None = None, max_v: float | None = None):
        o = meta["observation"]
        self.meta = meta
        self.slices = {k: tuple(v) for k, v in o["slices"].items()}
        self.size = int(o["size"])
        self.frames = int(o["frame_stack"])
        self.num_beams = int(o["num_beams"])
        self.min_range, self.max_range = float(o["lidar_min_range"]), float(o["lidar_max_range"])
        self.beam_angles = o["lidar_angle_min"] + o["lidar_angle_increment"] * np.arange(
            self.num_beams
        )
        self.full_circle = o["lidar_fov"] >= 2 * math.pi - 1e-6
        # policies exported before the option have none: every return kept
        self.hide_cone = math.radians(float(o.get("hide_beyond_goal", 0.0)))
        self.neighbor_kind = bool(o.get("neighbor_kind", False))  # a person's flag is 2
        robot = meta["robot"]
        for name, value, unit in (("radius", radius, "m"), ("max_v", max_v, "m/s")):
            lo, hi = (float(x) for x in robot[name])
            if value is not None and not (value > 0 and lo - 1e-6 <= value <= hi + 1e-6):
                raise ValueError(
                    f"{name}: {value!r} {unit} is outside the range the policy trained on, "
                    f"[{lo:g}, {hi:g}] {unit} (policy.json robot.{name}): leave it unset for "
                    f"{hi:g}, or retrain with env.robot.{name} covering it"
                )
        self.radius = float(radius if radius is not None else robot["radius"][1])
        self.max_v = float(max_v if max_v is not None else robot["max_v"][1])
        self.max_w = float(robot["max_w"])
        self.kind = meta["action"]["kinematics"]
        self.reset()

    def reset(self) -> None:
        self._scans: list[np.ndarray] = []
        self.prev_action = np.zeros(2, np.float32)

    def scan_from_laserscan(self, ranges, angle_min, angle_increment, range_min, range_max):
        """A LaserScan's fields -> the policy's beams in metres (B,)."""
        return resample_scan(
            ranges,
            angle_min,
            angle_increment,
            range_min,
            range_max,
            self.beam_angles,
            self.full_circle,
            self.max_range,
        )

    @staticmethod
    def goal_in_robot_frame(pose_xy_yaw: Sequence[float], goal_xy: Sequence[float]) -> np.ndarray:
        """World-frame goal -> robot frame, from an odometry pose (x, y, yaw)."""
        x, y, yaw = pose_xy_yaw
        dx, dy = goal_xy[0] - x, goal_xy[1] - y
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * dx + s * dy, -s * dx + c * dy])

    def build(
        self,
        scan_m: np.ndarray,
        goal_robot: Sequence[float],
        velocity: Sequence[float],
        neighbors: np.ndarray | None = None,
    ) -> np.ndarray:
        """The (obs_dim,) observation.

        Args:
            scan_m: (B,) policy beams in metres (see :meth:`scan_from_laserscan`).
            goal_robot: goal (x, y) in the robot frame (m).
            velocity: measured (v, omega) for differential drive (m/s, rad/s) or body
                (vx, vy) for holonomic robots (m/s).
            neighbors: (K, 6) neighbour slots (:func:`jaxnav.deploy.neighbors.
                neighbor_slots`, or :meth:`neighbors_from_tracks`); None leaves them
                empty (flagged invalid), as for a robot that tracks no one.
        """
        scan_m = np.asarray(scan_m, np.float32)
        if scan_m.shape != (self.num_beams,):
            raise ValueError(
                f"scan has shape {scan_m.shape}, the policy expects ({self.num_beams},) beams"
            )
        if not self._scans:
            self._scans = [scan_m] * self.frames  # like the simulator's reset
        else:
            self._scans = (self._scans + [scan_m])[-self.frames :]
        obs = np.zeros(self.size, np.float32)
        lo, hi = self.slices["lidar"]
        lidar = np.clip(np.stack(self._scans), self.min_range, self.max_range) / self.max_range
        gx, gy = float(goal_robot[0]), float(goal_robot[1])
        dist, bearing = math.hypot(gx, gy), math.atan2(gy, gx)
        if self.hide_cone > 0:  # policy.json observation.hide_beyond_goal
            toward = np.abs(wrap_angle(self.beam_angles - bearing)) < self.hide_cone
            beyond = lidar * self.max_range > dist + self.radius
            lidar = np.where(toward[None] & beyond, 1.0, lidar)
        obs[lo:hi] = lidar.reshape(-1)
        lo, _ = self.slices["goal"]
        obs[lo : lo + 3] = (dist, math.cos(bearing), math.sin(bearing))
        lo, _ = self.slices["velocity"]
        if self.kind == "diff":
            obs[lo : lo + 2] = (velocity[0] / self.max_v, velocity[1] / self.max_w)
        else:
            obs[lo : lo + 2] = (velocity[0] / self.max_v, velocity[1] / self.max_v)
        lo, _ = self.slices["prev_action"]
        obs[lo : lo + 2] = self.prev_action
        lo, _ = self.slices["self"]
        obs[lo : lo + 2] = (self.radius, self.max_v)
        lo, hi = self.slices["neighbors"]
        if neighbors is not None and hi > lo:
            obs[lo:hi] = np.asarray(neighbors, np.float32).reshape(hi - lo)
        return obs

    def neighbors_from_tracks(
        self, pose_xy_yaw: Sequence[float], velocity: Sequence[float], others: np.ndarray
    ) -> np.ndarray:
        """The policy's (K, 6) neighbour slots from tracked discs ``others`` (M, 5):
        x, y, vx, vy, radius in the odometry frame of ``pose_xy_yaw`` (a fleet's shared
        odometry, a people tracker), the robot itself left out; ``velocity`` as in
        :meth:`build`. A 6th column (1 a person, 0 a robot) marks the people for a
        policy trained with ``neighbor_kind`` (see :func:`neighbor_slots`)."""
        c, s = math.cos(pose_xy_yaw[2]), math.sin(pose_xy_yaw[2])
        if self.kind == "diff":
            vel_world = (velocity[0] * c, velocity[0] * s)
        else:  # body (vx, vy) -> odometry frame
            vel_world = (c * velocity[0] - s * velocity[1], s * velocity[0] + c * velocity[1])
        lo, hi = self.slices["neighbors"]
        k = (hi - lo) // NEIGHBOR_FEATURES
        return neighbor_slots(pose_xy_yaw, vel_world, self.radius, others, k, self.neighbor_kind)

    def record_action(self, action: np.ndarray) -> None:
        """Remember the action sent (``policy.act``: a normalized (2,) action or
        a discrete index) as the next observation's prev_action."""
        a = np.asarray(action)
        if a.ndim == 0:  # discrete: the simulator records the table row
            a = np.asarray(self.meta["action"]["table"], np.float32)[int(a)]
        self.prev_action = a.astype(np.float32).reshape(2)
