"""Drives the ROS 1 nodes for tests/test_ros1_nodes.py (run with the rospy interpreter,
/usr/bin/python3): publishes /clock (sim time at 2x wall speed), LaserScan on /scan_raw,
Odometry on /odom (and on each of the config's ``neighbors`` topics), a latched
nav_msgs/Path on /plan (the config's ``plan``, if any) and one goal,
through phases given on the command line, and records every /cmd_vel and /safe_cmd_vel
it receives (sim and wall time; linear.x, then angular.z or, with ``holonomic``,
linear.y) into a JSON file. ``monitor: false`` runs without the safety monitor.

    python3 tests/ros1_driver.py CONFIG.json OUT.json
"""

from __future__ import annotations

import json
import math
import sys
import time


def main() -> int:
    import rosgraph
    import rospy
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry, Path
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import LaserScan

    cfg = json.loads(open(sys.argv[1]).read())
    rospy.init_node("jaxnav_test_driver", disable_signals=True)
    clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
    scan_pub = rospy.Publisher("/scan_raw", LaserScan, queue_size=10)
    odom_pub = rospy.Publisher("/odom", Odometry, queue_size=10)
    goal_pub = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
    speed, t_sim0, wall0 = float(cfg["speed"]), float(cfg["t0"]), time.monotonic()
    sim = lambda: t_sim0 + speed * (time.monotonic() - wall0)
    got: list = []

    second = "y" if cfg.get("holonomic") else "z"

    def recorder(topic):
        def cb(m):
            w = m.linear.y if second == "y" else m.angular.z
            got.append([topic, sim(), time.monotonic() - wall0, m.linear.x, w])

        return cb

    cmd_sub = rospy.Subscriber("/cmd_vel", Twist, recorder("cmd"), queue_size=100)
    safe_sub = rospy.Subscriber("/safe_cmd_vel", Twist, recorder("safe"), queue_size=100)

    def scan_msg(ranges, t):
        m = LaserScan()
        m.header.stamp, m.header.frame_id = rospy.Time.from_sec(t), "base_scan"
        m.angle_min, m.angle_increment = cfg["angle_min"], cfg["angle_increment"]
        m.angle_max = m.angle_min + m.angle_increment * (len(ranges) - 1)
        m.range_min, m.range_max = cfg["range_min"], cfg["range_max"]
        m.ranges = ranges
        return m

    def odom_msg(t, pose, twist):
        """Odometry at ``pose`` (x, y, yaw) with body ``twist`` (linear x, y, angular z)."""
        m = Odometry()
        m.header.stamp, m.header.frame_id, m.child_frame_id = (
            rospy.Time.from_sec(t),
            "odom",
            "base_link",
        )
        x, y, yaw = pose
        m.pose.pose.position.x, m.pose.pose.position.y = x, y
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        tw = m.twist.twist
        tw.linear.x, tw.linear.y, tw.angular.z = twist
        return m

    # this robot's twist: "vel" is (v, omega) of a diff-drive robot or (vx, vy) of a
    # holonomic one
    own_twist = (
        (cfg["vel"][0], cfg["vel"][1], 0.0)
        if cfg.get("holonomic")
        else (cfg["vel"][0], 0.0, cfg["vel"][1])
    )
    neighbors = [
        (rospy.Publisher(n["topic"], Odometry, queue_size=10), n["pose"], n["twist"])
        for n in cfg.get("neighbors", [])
    ]
    plan_pub = None
    if cfg.get("plan"):  # a global plan, latched on /plan before the goal
        plan_pub = rospy.Publisher("/plan", Path, queue_size=1, latch=True)
        plan = Path()
        plan.header.frame_id = "odom"
        for x, y in cfg["plan"]:
            p = PoseStamped()
            p.header.frame_id = "odom"
            p.pose.position.x, p.pose.position.y = x, y
            p.pose.orientation.w = 1.0
            plan.poses.append(p)
        plan_pub.publish(plan)

    def run(until_sim, scan, connected=None, deadline_wall=None):
        """Publish clock every 5 ms wall and scan/odom every 0.1 s sim until ``until_sim``
        (or, with ``connected``, until it returns True)."""
        next_sensor = 0.0
        while True:
            now = sim()
            clock_pub.publish(Clock(clock=rospy.Time.from_sec(now)))
            if now >= next_sensor:
                if scan is not None:
                    scan_pub.publish(scan_msg(scan, now))
                odom_pub.publish(odom_msg(now, cfg["pose"], own_twist))
                for pub, pose, twist in neighbors:
                    pub.publish(odom_msg(now, pose, twist))
                next_sensor = now + 0.1
            if connected is not None and connected():
                return now
            if deadline_wall is not None and time.monotonic() - wall0 > deadline_wall:
                raise SystemExit("driver: the nodes did not connect in time")
            if until_sim is not None and now >= until_sim:
                return now
            time.sleep(0.005)

    master = rosgraph.Master("/jaxnav_test_driver")

    def subscribers(topic):
        _, subs, _ = master.getSystemState()
        return next((nodes for t, nodes in subs if t == topic), [])

    monitor = cfg.get("monitor", True)
    ready = lambda: (
        scan_pub.get_num_connections() >= (2 if monitor else 1)
        and odom_pub.get_num_connections() >= 1
        and goal_pub.get_num_connections() >= 1
        and cmd_sub.get_num_connections() >= 1  # publishers: the policy node
        and all(pub.get_num_connections() >= 1 for pub, _, _ in neighbors)
        and (plan_pub is None or plan_pub.get_num_connections() >= 1)
        and (
            not monitor
            or (
                safe_sub.get_num_connections() >= 1  # the monitor
                and "/jaxnav_safety_monitor" in subscribers("/cmd_vel")
            )
        )
    )
    phases = {"connected": run(None, cfg["scans"]["clear"], ready, cfg["connect_timeout"])}
    goal = PoseStamped()
    goal.header.frame_id = "odom"
    goal.pose.position.x, goal.pose.position.y = cfg["goal"]
    goal.pose.orientation.w = 1.0
    phases["goal"] = sim()
    got.append(["goal", phases["goal"], time.monotonic() - wall0, 0.0, 0.0])
    goal_pub.publish(goal)
    for name, duration, scan in cfg["phases"]:
        phases[name] = sim()
        run(phases[name] + duration, None if scan is None else cfg["scans"][scan])
    phases["end"] = sim()
    with open(sys.argv[2], "w") as f:
        json.dump({"phases": phases, "messages": got}, f)
    rospy.signal_shutdown("done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
