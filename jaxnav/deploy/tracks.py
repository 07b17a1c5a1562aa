"""Neighbour tracks from other robots' odometry, for a policy that observes neighbours.

A fleet that shares one odometry frame (a common map, or odometry started from known
poses) can give each robot the others' ``nav_msgs/Odometry``: the pose in that frame
and the twist in each robot's own body frame (REP 105's ``child_frame_id``). A
:class:`Tracks` keeps the latest of each, turned into the (x, y, vx, vy, radius) rows
:meth:`jaxnav.deploy.PolicyRunner.step` takes as ``others``, and drops a robot whose
odometry has gone quiet for longer than ``timeout`` s: a stale track would put a robot
where it no longer is. The ROS nodes feed it (``~neighbors``); it is NumPy only.
"""

from __future__ import annotations

import math

import numpy as np


def track_from_odometry(
    x: float, y: float, yaw: float, vx_body: float, vy_body: float, radius: float
) -> tuple[float, float, float, float, float]:
    """One robot's track from its odometry: position (m) and heading (rad) in the shared
    frame, body-frame twist (m/s) -> (x, y, vx, vy, radius) with the velocity turned
    into the shared frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (x, y, c * vx_body - s * vy_body, s * vx_body + c * vy_body, radius)


class Tracks:
    """The latest track of each neighbour by name, as of ROS (or any monotonic) time."""

    def __init__(self, timeout: float = 0.5) -> None:
        if not timeout > 0:
            raise ValueError(f"track_timeout: must be > 0 s, got {timeout}")
        self.timeout = float(timeout)
        self._latest: dict[str, tuple[float, tuple[float, ...]]] = {}

    def update(self, name: str, t: float, track: tuple[float, ...]) -> None:
        """Record ``name``'s track (x, y, vx, vy, radius) as seen at time ``t`` (s)."""
        self._latest[name] = (float(t), tuple(float(v) for v in track))

    def fresh(self, now: float) -> np.ndarray:
        """(M, 5) the tracks seen within ``timeout`` s of ``now``, in name order."""
        rows = [track for _, (t, track) in sorted(self._latest.items()) if now - t <= self.timeout]
        return np.asarray(rows, np.float64).reshape(-1, 5)

    def stale(self, now: float) -> list[str]:
        """The names whose last track is older than ``timeout`` s (for a warning)."""
        return sorted(n for n, (t, _) in self._latest.items() if now - t > self.timeout)
