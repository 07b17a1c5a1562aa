"""Run exported policies with NumPy alone (this package never imports jax).

from jaxnav.deploy import ObservationBuilder, load_policy, shield
policy = load_policy("policy.npz")
builder = ObservationBuilder(policy.meta)
scan = builder.scan_from_laserscan(msg.ranges, msg.angle_min, msg.angle_increment,
                                   msg.range_min, msg.range_max)
obs = builder.build(scan, builder.goal_in_robot_frame(pose, goal), (v, omega))
v_cmd, w_cmd = policy.command(obs)
builder.record_action(policy.act(obs))

(``act`` and ``command`` run the network in policy.json's goal frame, drive straight to
the goal where its open-space rule finds the way clear, and pass the action through
its velocity filter, where it has them); or, the same step with the
acceleration limits and the shield, as the ROS nodes run it::

runner = PolicyRunner(load_policy(resolve_policy("policy.npz")))
cmd = runner.step(runner.scan(msg.ranges, ...), (x, y, yaw), (v, omega), goal_xy)
"""

from jaxnav.deploy.dodge import DodgeSpec
from jaxnav.deploy.observation import ObservationBuilder, resample_scan, scan_readings
from jaxnav.deploy.open_space import OpenSpaceSpec
from jaxnav.deploy.policy import Policy, PolicyFileError, load_policy
from jaxnav.deploy.progress import ProgressChecker
from jaxnav.deploy.rate import RateMonitor
from jaxnav.deploy.resolve import resolve_policy, shipped_policies
from jaxnav.deploy.route import RouteSpec
from jaxnav.deploy.runner import (
    LIMIT_FROM,
    Command,
    PolicyRunner,
    limit_acceleration,
    twist_from_command,
    velocity_from_twist,
    yaw_of_quaternion,
)
from jaxnav.deploy.shield import ShieldResult, front_nearest, shield, too_close
from jaxnav.deploy.tracks import Tracks, track_from_odometry
from jaxnav.deploy.velocity_filter import FilterSpec, filter_velocity

__all__ = [
    "LIMIT_FROM",
    "Command",
    "DodgeSpec",
    "FilterSpec",
    "ObservationBuilder",
    "OpenSpaceSpec",
    "Policy",
    "PolicyFileError",
    "PolicyRunner",
    "ProgressChecker",
    "RateMonitor",
    "RouteSpec",
    "ShieldResult",
    "Tracks",
    "filter_velocity",
    "front_nearest",
    "limit_acceleration",
    "load_policy",
    "resample_scan",
    "resolve_policy",
    "scan_readings",
    "shield",
    "shipped_policies",
    "too_close",
    "track_from_odometry",
    "twist_from_command",
    "velocity_from_twist",
    "yaw_of_quaternion",
]
