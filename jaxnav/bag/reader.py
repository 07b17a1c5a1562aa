"""Reading ROS 1 (``.bag``) and ROS 2 (a folder with ``metadata.yaml``) bags into NumPy
arrays, with ``rosbags`` (imported here only, lazily: the optional ``[ros]`` extra).

Times are the bag's record times in seconds (the clock ``rosbag play`` replays, and the
only one a ``geometry_msgs/Twist`` has), so every topic of a bag shares one time axis.
Every error is a :class:`BagError`: one line naming the bag, the topic and the fix.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from jaxnav.config import ConfigError
from jaxnav.deploy.runner import yaw_of_quaternion

ODOMETRY = ("nav_msgs/msg/Odometry",)
LASERSCAN = ("sensor_msgs/msg/LaserScan",)
TWIST = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
POSE = ("geometry_msgs/msg/PoseStamped",)


class BagError(ConfigError):
    """A bag that cannot be read as asked (missing, unreadable, a missing topic, a topic
    of the wrong type)."""

    def __init__(self, key: str, message: str):
        super().__init__(key, message)


@dataclasses.dataclass
class Odometry:
    """nav_msgs/Odometry of one topic: t (K,) s; pos (K, 2) m; yaw (K,) rad; twist (K, 3)
    body-frame (vx m/s, vy m/s, omega rad/s); frame, child: frame ids."""

    t: np.ndarray
    pos: np.ndarray
    yaw: np.ndarray
    twist: np.ndarray
    frame: str = ""
    child: str = ""


@dataclasses.dataclass
class Scans:
    """sensor_msgs/LaserScan of one topic: t (S,) s; ranges: S arrays (R_i,) m (raw, REP
    117 values kept); angle_min, angle_increment, range_min, range_max: (S,); frame id."""

    t: np.ndarray
    ranges: list[np.ndarray]
    angle_min: np.ndarray
    angle_increment: np.ndarray
    range_min: np.ndarray
    range_max: np.ndarray
    frame: str = ""

    def fields(self, i: int) -> tuple[np.ndarray, float, float, float, float]:
        """Scan ``i`` as the LaserScan fields jaxnav.deploy takes."""
        return (
            self.ranges[i],
            float(self.angle_min[i]),
            float(self.angle_increment[i]),
            float(self.range_min[i]),
            float(self.range_max[i]),
        )


@dataclasses.dataclass
class Twists:
    """geometry_msgs/Twist (or TwistStamped) of one topic: t (K,) s; linear (K, 2) m/s
    (x, y); angular (K,) rad/s (z)."""

    t: np.ndarray
    linear: np.ndarray
    angular: np.ndarray


@dataclasses.dataclass
class Poses:
    """geometry_msgs/PoseStamped of one topic: t (K,) s; xy (K, 2) m; frame id."""

    t: np.ndarray
    xy: np.ndarray
    frame: str = ""


class Bag:
    """An open bag. Use as a context manager; ``read_*`` load one topic each."""

    def __init__(self, path: str | Path):
        self.path = Path(path).expanduser()
        try:
            from rosbags.highlevel import AnyReader
            from rosbags.typesys import Stores, get_typestore
        except ImportError:
            raise BagError("bag", "the bag tools need rosbags: pip install 'jaxnav[ros]'") from None
        if not self.path.exists():
            raise BagError("bag", f"{self.path}: no such bag file or folder")
        try:
            # ROS 2 bags written before Iron carry no message definitions: read them as Humble's
            self._reader = AnyReader(
                [self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)
            )
            self._reader.open()
        except Exception as e:  # rosbags raises its own error types per format
            msg = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise BagError(
                "bag", f"{self.path}: not a readable ROS 1 .bag or ROS 2 bag folder ({msg})"
            ) from None

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: Any) -> None:
        self._reader.close()

    def topics(self) -> dict[str, str]:
        """{topic: message type} (``pkg/msg/Name``)."""
        return {c.topic: c.msgtype for c in self._reader.connections}

    def _messages(self, topic: str, types: tuple[str, ...], option: str) -> Iterator:
        have = self.topics()
        listing = ", ".join(f"{k} ({v})" for k, v in sorted(have.items())) or "none"
        if topic not in have:
            raise BagError(
                option, f"{self.path}: no topic {topic} (topics: {listing}); pass {option} TOPIC"
            )
        if have[topic] not in types:
            raise BagError(
                option,
                f"{self.path}: {topic} is {have[topic]}, expected {' or '.join(types)}; "
                f"pass {option} with a topic of that type",
            )
        conns = [c for c in self._reader.connections if c.topic == topic]
        for conn, stamp, raw in self._reader.messages(connections=conns):
            yield stamp * 1e-9, self._reader.deserialize(raw, conn.msgtype)

    def read_odometry(self, topic: str = "/odom", option: str = "--odom") -> Odometry:
        t, pos, yaw, tw = [], [], [], []
        frame = child = ""
        for stamp, m in self._messages(topic, ODOMETRY, option):
            p, q = m.pose.pose.position, m.pose.pose.orientation
            (
                t.append(stamp),
                pos.append((p.x, p.y)),
                yaw.append(yaw_of_quaternion(q.x, q.y, q.z, q.w)),
            )
            v = m.twist.twist
            tw.append((v.linear.x, v.linear.y, v.angular.z))
            frame, child = m.header.frame_id, m.child_frame_id
        if not t:
            raise BagError(option, f"{self.path}: {topic} has no messages")
        return Odometry(
            np.asarray(t),
            np.asarray(pos, float),
            np.asarray(yaw, float),
            np.asarray(tw, float),
            frame,
            child,
        )

    def read_scans(self, topic: str = "/scan", option: str = "--scan") -> Scans:
        t, ranges, amin, inc, rmin, rmax = [], [], [], [], [], []
        frame = ""
        for stamp, m in self._messages(topic, LASERSCAN, option):
            t.append(stamp)
            ranges.append(np.asarray(m.ranges, np.float64))
            amin.append(m.angle_min), inc.append(m.angle_increment)
            rmin.append(m.range_min), rmax.append(m.range_max)
            frame = m.header.frame_id
        if not t:
            raise BagError(option, f"{self.path}: {topic} has no messages")
        f = lambda x: np.asarray(x, float)
        return Scans(f(t), ranges, f(amin), f(inc), f(rmin), f(rmax), frame)

    def read_twists(self, topic: str = "/cmd_vel", option: str = "--cmd") -> Twists:
        t, lin, ang = [], [], []
        for stamp, m in self._messages(topic, TWIST, option):
            tw = getattr(m, "twist", m)  # TwistStamped wraps a Twist
            t.append(stamp), lin.append((tw.linear.x, tw.linear.y)), ang.append(tw.angular.z)
        if not t:
            raise BagError(option, f"{self.path}: {topic} has no messages")
        return Twists(np.asarray(t), np.asarray(lin, float), np.asarray(ang, float))

    def read_poses(self, topic: str, option: str = "--goal") -> Poses:
        t, xy = [], []
        frame = ""
        for stamp, m in self._messages(topic, POSE, option):
            t.append(stamp), xy.append((m.pose.position.x, m.pose.position.y))
            frame = m.header.frame_id
        return Poses(np.asarray(t, float), np.asarray(xy, float).reshape(-1, 2), frame)


def latest_before(t: np.ndarray, at: np.ndarray) -> np.ndarray:
    """(Q,) index of the last of the sorted times ``t`` (K,) at or before each ``at``
    (Q,) s; -1 where none is."""
    return np.searchsorted(np.asarray(t), np.asarray(at), side="right") - 1
