"""Run exported policies with NumPy alone (this package never imports jax).

from jaxnav.deploy import ObservationBuilder, load_policy, shield
policy = load_policy("policy.npz")
builder = ObservationBuilder(policy.meta)
scan = builder.scan_from_laserscan(msg.ranges, msg.angle_min, msg.angle_increment,
                                   msg.range_min, msg.range_max)
obs = builder.build(scan, builder.goal_in_robot_frame(pose, goal), (v, omega))
v_cmd, w_cmd = policy.command(obs)
builder.record_action(policy.raw_action(obs))
"""

from jaxnav.deploy.observation import ObservationBuilder, resample_scan
from jaxnav.deploy.policy import Policy, PolicyFileError, load_policy
from jaxnav.deploy.shield import ShieldResult, shield

__all__ = [
    "ObservationBuilder",
    "Policy",
    "PolicyFileError",
    "ShieldResult",
    "load_policy",
    "resample_scan",
    "shield",
]
