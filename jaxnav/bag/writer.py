"""Writing ROS 1 (``.bag``) and ROS 2 (bag folder) files with ``rosbags``: LaserScan,
Odometry, Twist, PoseStamped and TF messages built from NumPy values.

ROS 1 bags carry the Noetic message definitions (the md5 sums ``rosbag play`` and RViz
check); ROS 2 bags Humble's, CDR-serialized, in a sqlite3 folder (format version 9).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

# tf2_msgs is not in rosbags' Noetic store; its definition (md5 94810edda583a504dfda3829e70d7eec)
TF_MESSAGE = "geometry_msgs/TransformStamped[] transforms"


class BagWriter:
    """Messages into a new bag: ROS 1 when ``path`` ends in ``.bag``, else a ROS 2 folder.

    Use as a context manager; each ``write_*`` takes the time ``t`` in seconds, used for
    both the header stamp and the record time.
    """

    def __init__(self, path: str | Path):
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.path = Path(path)
        self.ros1 = self.path.suffix == ".bag"
        if self.ros1:
            from rosbags.rosbag1 import Writer

            self.ts = get_typestore(Stores.ROS1_NOETIC)
            self.ts.register(get_types_from_msg(TF_MESSAGE, "tf2_msgs/msg/TFMessage"))
            self._writer = Writer(self.path)
        else:
            from rosbags.rosbag2 import Writer

            self.ts = get_typestore(Stores.ROS2_HUMBLE)
            self._writer = Writer(self.path, version=9)
        self._conns: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self.T = self.ts.types

    def __enter__(self) -> BagWriter:
        self._writer.open()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._writer.close()

    # -- message parts ---------------------------------------------------------------------
    def _time(self, t: float):
        sec = math.floor(t)
        return self.T["builtin_interfaces/msg/Time"](
            sec=int(sec), nanosec=int(round((t - sec) * 1e9))
        )

    def _header(self, topic: str, t: float, frame: str):
        H = self.T["std_msgs/msg/Header"]
        if self.ros1:
            seq = self._seq.get(topic, 0)
            self._seq[topic] = seq + 1
            return H(seq=seq, stamp=self._time(t), frame_id=frame)
        return H(stamp=self._time(t), frame_id=frame)

    def _vec(self, x=0.0, y=0.0, z=0.0):
        return self.T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def _quat(self, yaw: float):
        return self.T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        )

    def _twist(self, vx: float, vy: float, w: float):
        return self.T["geometry_msgs/msg/Twist"](linear=self._vec(vx, vy), angular=self._vec(z=w))

    def _write(self, topic: str, msgtype: str, t: float, msg: Any) -> None:
        if topic not in self._conns:
            self._conns[topic] = self._writer.add_connection(topic, msgtype, typestore=self.ts)
        raw = (
            self.ts.serialize_ros1(msg, msgtype)
            if self.ros1
            else self.ts.serialize_cdr(msg, msgtype)
        )
        self._writer.write(self._conns[topic], int(round(t * 1e9)), raw)

    # -- messages --------------------------------------------------------------------------
    def write_scan(
        self,
        topic: str,
        t: float,
        frame: str,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        scan_time: float = 0.0,
    ) -> None:
        """sensor_msgs/LaserScan: ranges (R,) m, angles rad."""
        r = np.asarray(ranges, np.float32)
        msg = self.T["sensor_msgs/msg/LaserScan"](
            header=self._header(topic, t, frame),
            angle_min=float(angle_min),
            angle_max=float(angle_min + angle_increment * (len(r) - 1)),
            angle_increment=float(angle_increment),
            time_increment=0.0,
            scan_time=float(scan_time),
            range_min=float(range_min),
            range_max=float(range_max),
            ranges=r,
            intensities=np.zeros(0, np.float32),
        )
        self._write(topic, "sensor_msgs/msg/LaserScan", t, msg)

    def write_odometry(
        self,
        topic: str,
        t: float,
        frame: str,
        child: str,
        x: float,
        y: float,
        yaw: float,
        vx: float,
        vy: float,
        w: float,
    ) -> None:
        """nav_msgs/Odometry: pose (m, rad) in ``frame``, body twist (m/s, rad/s)."""
        g = self.T
        pose = g["geometry_msgs/msg/Pose"](
            position=g["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=self._quat(yaw),
        )
        cov = np.zeros(36, np.float64)
        msg = g["nav_msgs/msg/Odometry"](
            header=self._header(topic, t, frame),
            child_frame_id=child,
            pose=g["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
            twist=g["geometry_msgs/msg/TwistWithCovariance"](
                twist=self._twist(vx, vy, w), covariance=cov.copy()
            ),
        )
        self._write(topic, "nav_msgs/msg/Odometry", t, msg)

    def write_twist(self, topic: str, t: float, vx: float, vy: float, w: float) -> None:
        """geometry_msgs/Twist (m/s, rad/s)."""
        self._write(topic, "geometry_msgs/msg/Twist", t, self._twist(vx, vy, w))

    def write_pose(
        self, topic: str, t: float, frame: str, x: float, y: float, yaw: float = 0.0
    ) -> None:
        """geometry_msgs/PoseStamped (m, rad)."""
        g = self.T
        pose = g["geometry_msgs/msg/Pose"](
            position=g["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=self._quat(yaw),
        )
        msg = g["geometry_msgs/msg/PoseStamped"](header=self._header(topic, t, frame), pose=pose)
        self._write(topic, "geometry_msgs/msg/PoseStamped", t, msg)

    def write_tf(
        self, topic: str, t: float, frame: str, child: str, x: float, y: float, yaw: float
    ) -> None:
        """tf2_msgs/TFMessage with one transform ``frame`` -> ``child`` (m, rad)."""
        g = self.T
        tf = g["geometry_msgs/msg/TransformStamped"](
            header=self._header(topic, t, frame),
            child_frame_id=child,
            transform=g["geometry_msgs/msg/Transform"](
                translation=self._vec(x, y), rotation=self._quat(yaw)
            ),
        )
        self._write(
            topic, "tf2_msgs/msg/TFMessage", t, g["tf2_msgs/msg/TFMessage"](transforms=[tf])
        )
