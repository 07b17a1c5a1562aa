"""ROS 2 node running an exported jaxnav policy: scan + odometry + goal -> cmd_vel.

    python scripts/ros2_policy_node.py --ros-args -p policy:=runs/.../policy.npz \
        -p scan_topic:=scan -p odom_topic:=odom -p goal_topic:=goal_pose \
        -p cmd_topic:=cmd_vel -p stamped:=false -r __ns:=/robot1

Parameters: ``policy`` (a policy.npz path or a shipped name; default
``turtlebot3-generalist``), ``scan_topic``, ``odom_topic``, ``goal_topic``
(geometry_msgs/PoseStamped in the odometry frame), ``cmd_topic``, ``stamped`` (publish
TwistStamped, as newer ROS 2 releases expect, instead of Twist), ``frame_id`` (of the
stamped command), ``stop_distance`` (safety shield, m), ``goal_tolerance`` (m),
``limit_acceleration`` (hold commands to the trained acceleration limits),
``limit_from`` (``odometry``, from the measured velocity, or ``command``, from the last
command sent, for a base whose odometry lags), ``progress_radius`` / ``progress_timeout``
(m, s; 0.5 and 10 as nav2's progress checker: a warning when the robot, not at its goal,
has not left a disc of that radius for that long; timeout 0 turns it off), ``radius`` /
``max_v`` (m, m/s: this robot's, for a policy trained on a range of robots such as
``multirobot-anyn``; 0, the default, takes the top of policy.json's ranges; a value
outside them is refused). Several
robots share one graph through namespaces. All message-to-observation logic lives in
``jaxnav.deploy`` (tested there); rclpy is imported here only.
"""

from __future__ import annotations

import math
import time


def main() -> None:
    import rclpy
    from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from sensor_msgs.msg import LaserScan

    from jaxnav.deploy import (
        PolicyRunner,
        ProgressChecker,
        load_policy,
        twist_from_command,
        velocity_from_twist,
        yaw_of_quaternion,
    )
    from jaxnav.deploy.progress import PROGRESS_RADIUS, PROGRESS_TIMEOUT

    class PolicyNode(Node):
        def __init__(self):
            super().__init__("jaxnav_policy")
            p = {
                name: self.declare_parameter(name, default).value
                for name, default in (
                    ("policy", "turtlebot3-generalist"),  # a shipped name or a path
                    ("scan_topic", "scan"),
                    ("odom_topic", "odom"),
                    ("goal_topic", "goal_pose"),
                    ("cmd_topic", "cmd_vel"),
                    ("stamped", False),
                    ("frame_id", "base_link"),
                    ("stop_distance", 0.2),
                    ("goal_tolerance", 0.2),
                    ("limit_acceleration", True),
                    ("limit_from", "odometry"),  # or "command", for a lagging odometry
                    ("progress_radius", PROGRESS_RADIUS),
                    ("progress_timeout", PROGRESS_TIMEOUT),  # 0: no progress check
                    # this robot's radius (m) and top speed (m/s); <= 0: the top of the
                    # policy's ranges (a ROS 2 parameter's type is fixed by its default)
                    ("radius", 0.0),
                    ("max_v", 0.0),
                )
            }
            self.p = p
            self.policy = load_policy(p["policy"])
            self.get_logger().info(f"jaxnav policy: {self.policy.source} ({p['policy']})")
            # the same control step as the ROS 1 node and bag replay (jaxnav.deploy)
            self.runner = PolicyRunner(
                self.policy,
                stop_distance=p["stop_distance"],
                goal_tolerance=p["goal_tolerance"],
                limit_acceleration=p["limit_acceleration"],
                limit_from=p["limit_from"],
                radius=p["radius"] if p["radius"] > 0 else None,
                max_v=p["max_v"] if p["max_v"] > 0 else None,
            )
            self.dt = self.runner.dt
            self.progress = None
            if float(p["progress_timeout"]) != 0:
                self.progress = ProgressChecker(p["progress_radius"], p["progress_timeout"])
            self.scan = self.pose = self.vel = self.goal = None
            self.create_subscription(LaserScan, p["scan_topic"], self.on_scan, 10)
            self.create_subscription(Odometry, p["odom_topic"], self.on_odom, 10)
            self.create_subscription(PoseStamped, p["goal_topic"], self.on_goal, 10)
            msg_type = TwistStamped if p["stamped"] else Twist
            self.pub = self.create_publisher(msg_type, p["cmd_topic"], 10)
            self.timer = self.create_timer(self.dt, self.tick)
            self.ticks: list[float] = []

        def on_scan(self, m):
            self.scan = self.runner.scan(
                m.ranges, m.angle_min, m.angle_increment, m.range_min, m.range_max
            )

        def on_odom(self, m):
            q = m.pose.pose.orientation
            yaw = yaw_of_quaternion(q.x, q.y, q.z, q.w)
            self.pose = (m.pose.pose.position.x, m.pose.pose.position.y, yaw)
            tw = m.twist.twist
            self.vel = velocity_from_twist(
                self.runner.kinematics, tw.linear.x, tw.linear.y, tw.angular.z
            )

        def on_goal(self, m):
            self.goal = (m.pose.position.x, m.pose.position.y)
            self.runner.reset()
            if self.progress is not None:
                self.progress.reset()

        def publish(self, v, w):
            if self.p["stamped"]:
                msg = TwistStamped()
                msg.header.stamp = self.get_clock().now().to_msg()
                msg.header.frame_id = self.p["frame_id"]
                twist = msg.twist
            else:
                msg = twist = Twist()
            twist.linear.x, twist.linear.y, twist.angular.z = twist_from_command(
                self.runner.kinematics, v, w
            )
            self.pub.publish(msg)

        def tick(self):
            now = time.monotonic()
            self.ticks = (self.ticks + [now])[-20:]
            if len(self.ticks) == 20:
                rate = 19 / (self.ticks[-1] - self.ticks[0])
                if abs(rate * self.dt - 1.0) > 0.1:
                    self.get_logger().warn(
                        f"control rate {rate:.1f} Hz differs from the "
                        f"policy's {1 / self.dt:.1f} Hz by more than 10%"
                    )
            if self.scan is None or self.pose is None or self.goal is None:
                return
            cmd = self.runner.step(self.scan, self.pose, self.vel, self.goal)
            if cmd.stopped:
                self.get_logger().warn(cmd.reason)
            t = self.get_clock().now().nanoseconds * 1e-9  # honours use_sim_time
            if self.progress is not None and self.progress.check(t, self.pose[:2], not cmd.at_goal):
                far = math.hypot(self.goal[0] - self.pose[0], self.goal[1] - self.pose[1])
                self.get_logger().warn(self.progress.message(far), throttle_duration_sec=10.0)
            self.publish(cmd.v, cmd.w)

    rclpy.init()
    node = PolicyNode()
    try:
        rclpy.spin(node)
    finally:
        node.publish(0.0, 0.0)
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
