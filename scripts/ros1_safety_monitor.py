#!/usr/bin/env python3
"""ROS 1 (rospy) safety monitor, started before the policy node: relays ``cmd_vel`` to
``safe_cmd_vel`` and sends zero velocity instead when the nearest return in the front
sector is under ``~stop_distance`` (0.15 m), when commands go stale or when the scan does.

    PYTHONPATH=/path/to/jaxnav /usr/bin/python3 scripts/ros1_safety_monitor.py \
        scan:=/scan_raw _stop_distance:=0.15

Private parameters: ``~scan_topic`` (``scan``), ``~cmd_in`` (``cmd_vel``), ``~cmd_out``
(``safe_cmd_vel``: point the robot base there), ``~stop_distance`` (m, 0.15),
``~front_half_angle`` (rad, pi/6), ``~scan_yaw`` (rad, the scan frame's heading in the
base frame), ``~cmd_timeout`` and ``~scan_timeout`` (s, 0.5), ``~rate`` (Hz of the
watchdog that keeps sending zero while stopped, 20). Times are ROS time
(``/use_sim_time`` honoured).

The stop rule is ``jaxnav.deploy.front_nearest`` and ``jaxnav.deploy.too_close``, the
functions the policy's own shield decides with; this node only adds the relay and the
watchdog. The whole command is zeroed (not only forward motion, as the in-node shield
does): this is the independent last line, and at 0.15 m from the lidar a TurtleBot-size
robot is touching.
"""

from __future__ import annotations

import math
import sys
import threading


def main() -> int:
    import rospy
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import LaserScan

    from jaxnav.deploy import front_nearest, scan_readings, too_close

    rospy.init_node("jaxnav_safety_monitor")
    stop_distance = float(rospy.get_param("~stop_distance", 0.15))
    half = float(rospy.get_param("~front_half_angle", math.pi / 6))
    scan_yaw = float(rospy.get_param("~scan_yaw", 0.0))
    cmd_timeout = float(rospy.get_param("~cmd_timeout", 0.5))
    scan_timeout = float(rospy.get_param("~scan_timeout", 0.5))
    lock = threading.Lock()
    state: dict = {"nearest": None, "scan_t": 0.0, "cmd": None, "cmd_t": 0.0, "why": None}
    pub = rospy.Publisher(rospy.get_param("~cmd_out", "safe_cmd_vel"), Twist, queue_size=1)

    def blocked(now: float) -> str:
        """Why the robot must stand still now ("" when the command may pass)."""
        if state["nearest"] is None or now - state["scan_t"] > scan_timeout:
            return f"no scan for more than {scan_timeout:.2f} s"
        if state["cmd"] is None or now - state["cmd_t"] > cmd_timeout:
            return f"no command for more than {cmd_timeout:.2f} s"
        if too_close(state["nearest"], stop_distance):
            return f"obstacle {state['nearest']:.3f} m ahead (< {stop_distance:.2f} m)"
        return ""

    def send(now: float, watchdog: bool) -> None:
        why = blocked(now)
        if why != state["why"]:
            (rospy.logwarn if why else rospy.loginfo)(f"stop: {why}" if why else "relaying")
            state["why"] = why
        if why:
            pub.publish(Twist())
        elif not watchdog:
            pub.publish(state["cmd"])

    def on_scan(m: LaserScan) -> None:
        ang, metres = scan_readings(
            m.ranges, m.angle_min, m.angle_increment, m.range_min, m.range_max
        )
        with lock:
            state["nearest"] = front_nearest(metres, ang + scan_yaw, half)
            state["scan_t"] = rospy.get_time()
            if too_close(state["nearest"], stop_distance):
                send(state["scan_t"], True)  # stop now, not at the next command

    def on_cmd(m: Twist) -> None:
        with lock:
            state["cmd"], state["cmd_t"] = m, rospy.get_time()
            send(state["cmd_t"], False)

    def on_timer(_event) -> None:
        with lock:
            send(rospy.get_time(), True)

    rospy.Subscriber(rospy.get_param("~scan_topic", "scan"), LaserScan, on_scan, queue_size=1)
    rospy.Subscriber(rospy.get_param("~cmd_in", "cmd_vel"), Twist, on_cmd, queue_size=1)
    rospy.on_shutdown(lambda: pub.publish(Twist()))
    rospy.Timer(rospy.Duration(1.0 / float(rospy.get_param("~rate", 20.0))), on_timer)
    rospy.loginfo(f"safety monitor: stop under {stop_distance:.2f} m -> {pub.resolved_name}")
    rospy.spin()
    return 0


if __name__ == "__main__":
    sys.exit(main())
