#!/usr/bin/env python3
"""ROS 1 (rospy) node running an exported jaxnav policy: scan + odometry + goal -> cmd_vel.

    rosrun-free: PYTHONPATH=/path/to/jaxnav /usr/bin/python3 scripts/ros1_policy_node.py \
        _policy:=runs/.../policy.npz _scan_topic:=/scan_raw

Private parameters: ``~policy`` (a policy.npz path or a shipped policy name),
``~scan_topic`` (sensor_msgs/LaserScan, default ``scan``), ``~odom_topic``
(nav_msgs/Odometry, ``odom``), ``~goal_topic`` (geometry_msgs/PoseStamped in the
odometry frame, ``move_base_simple/goal`` as RViz's 2D Nav Goal sends it),
``~cmd_topic`` (geometry_msgs/Twist, ``cmd_vel``), ``~stop_distance`` (the in-node
shield, m, 0.2), ``~goal_tolerance`` (m, 0.2), ``~scan_timeout`` (s, 0.5: older scans
stop the robot), ``~limit_acceleration`` (true: commands held to the policy's trained
acceleration limits), ``~limit_from`` (``odometry``: the limit starts from the measured
velocity, as in training; ``command``: from the last command sent, for a base whose
odometry lags), ``~progress_radius`` / ``~progress_timeout`` (m, s; 0.5 and 10 as nav2's
progress checker: a warning when the robot, not at its goal, has not left a disc of that
radius for that long; timeout 0 turns it off), ``~radius`` / ``~max_v`` (m, m/s: this
robot's, for a policy trained on a range of robots such as ``multirobot-anyn``; its
observation states them and its holonomic commands are scaled by ``max_v``; default the
top of policy.json's ranges; a value outside them exits with code 2), ``~neighbors`` (a
list of the other robots' nav_msgs/Odometry topics, in the same odometry frame as this
robot's, for a policy that observes neighbours such as ``multirobot-anyn``: each becomes
a neighbour track, ``jaxnav.deploy.Tracks``), ``~neighbor_radius`` (m: theirs, default
this robot's), ``~track_timeout`` (s, 0.5: a quieter neighbour is dropped, with a
warning), ``~plan_topic`` (nav_msgs/Path in the odometry frame, a global planner's
plan such as move_base's ``~plan``; unset by default: the policy then steers to the goal
itself; set, it steers to the carrot on the latest plan that ends at the goal,
``jaxnav.deploy.route``), ``~dodge`` (``false`` by default; ``true`` or
``HORIZON:SWITCH`` in s, either followed by ``,KEY=VALUE`` DodgeSpec fields such as
``on,vel_error=0.05`` for a tracker with 0.1 m/s errors (RESULTS
round 22): the predictive dodge of ``jaxnav.deploy.dodge`` behind a
diff-drive policy, fed the ``~neighbors`` tracks, which a policy that observes no
neighbours then takes too), ``~lookahead`` and ``~plan_margin`` (m: how far ahead the
carrot may be and the margin kept beyond the robot's radius on the way to it, from the
scan; keep it below your planner's inflation beyond the radius), ``~rotate``
(degrees: a carrot farther off the heading is turned to in place; inf: never) and
``~plan_deviation`` (m: how far the plan may stray from the way to the carrot; inf:
unchecked) and ``~pursue`` (degrees: the pursuit arc to a carrot whose way is clear,
turning first beyond this; inf: never; RESULTS round 23); each left unset is the
policy's own setting (policy.json's ``route``, what ``route=policy`` evaluates), or
without one ``RouteSpec``'s default (``route=astar``). Topic
names are relative, so
namespaces and remapping (``scan:=/scan_raw``) work too. The control timer runs at the
policy's own rate (``policy.json`` action.dt) on ROS time, so ``/use_sim_time`` (a bag
played with ``--clock``, a simulator) is honoured; a warning says when the measured rate
is off.

All message-to-command logic is ``jaxnav.deploy.PolicyRunner`` (NumPy only, tested
there and by ``python -m jaxnav.bag replay``); rospy is imported here only. Run it with
the interpreter that has rospy (Debian: ``/usr/bin/python3``) and this repository on
``PYTHONPATH``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading

# ROS parameter -> the RouteSpec field it sets
ROUTE_PARAMS = {
    "lookahead": "lookahead",
    "plan_margin": "clear",
    "rotate": "rotate",
    "plan_deviation": "deviation",
    "pursue": "pursue",
}


def main() -> int:
    import rospy
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry, Path
    from sensor_msgs.msg import LaserScan

    from jaxnav.deploy import (
        LIMIT_FROM,
        PolicyFileError,
        PolicyRunner,
        ProgressChecker,
        RateMonitor,
        RouteSpec,
        Tracks,
        load_policy,
        resolve_policy,
        track_from_odometry,
        twist_from_command,
        velocity_from_twist,
        yaw_of_quaternion,
    )
    from jaxnav.deploy.dodge import parse_choice as parse_dodge
    from jaxnav.deploy.progress import PROGRESS_RADIUS, PROGRESS_TIMEOUT

    rospy.init_node("jaxnav_policy")
    spec = str(rospy.get_param("~policy", "turtlebot3-generalist"))  # name or path
    limit_from = str(rospy.get_param("~limit_from", "odometry"))
    if limit_from not in LIMIT_FROM:
        print(
            f"error: ~limit_from: {limit_from!r}, choose {' or '.join(LIMIT_FROM)}", file=sys.stderr
        )
        return 2
    # numbers: the shield and goal distances (m), and this robot's radius and top speed
    # (m, m/s; None: the top of the policy's ranges)
    num: dict = {}
    for name, default in (
        ("stop_distance", 0.2),
        ("goal_tolerance", 0.2),
        ("radius", None),
        ("max_v", None),
        ("neighbor_radius", None),
        ("track_timeout", 0.5),
    ):
        value = rospy.get_param(f"~{name}", default)
        try:
            num[name] = None if value is None else float(value)
        except (TypeError, ValueError):
            print(f"error: ~{name}: {value!r} is not a number", file=sys.stderr)
            return 2
    try:
        path = resolve_policy(spec)
        policy = load_policy(path)
    except (PolicyFileError, OSError, ValueError) as e:
        print(f"error: ~policy: {e}".splitlines()[0], file=sys.stderr)
        return 2
    plan_topic = str(rospy.get_param("~plan_topic", ""))
    # the route's parameters override the policy's own setting (policy.json's route,
    # RouteSpec's defaults without one); checked even without a plan topic: a typo
    # should not wait for one
    given = {}
    for name, field in ROUTE_PARAMS.items():
        if rospy.has_param(f"~{name}"):
            value = rospy.get_param(f"~{name}")
            try:
                given[field] = float(value)
            except (TypeError, ValueError):
                print(f"error: ~{name}: {value!r} is not a number", file=sys.stderr)
                return 2
    try:
        route = dataclasses.replace(policy.route or RouteSpec(), **given)
    except ValueError as e:  # "lookahead must be a positive number of metres, got -1.0"
        field = str(e).split()[0]
        name = {v: k for k, v in ROUTE_PARAMS.items()}.get(field, field)
        print(f"error: ~{name}: {name}{str(e)[len(field) :]}", file=sys.stderr)
        return 2
    choice = str(rospy.get_param("~dodge", "off")).lower()
    try:
        dodge = parse_dodge({"false": "off", "true": "on"}.get(choice, choice))
    except ValueError as e:
        print(f"error: ~dodge: {e} (or true, false)", file=sys.stderr)
        return 2
    try:
        runner = PolicyRunner(
            policy,
            stop_distance=num["stop_distance"],
            goal_tolerance=num["goal_tolerance"],
            # a string "false" (a launch file's arg) is false too
            limit_acceleration=str(rospy.get_param("~limit_acceleration", True)).lower()
            not in ("false", "0"),
            limit_from=limit_from,
            radius=num["radius"],
            max_v=num["max_v"],
            route=route if plan_topic else None,
            dodge=dodge,
        )
    except ValueError as e:  # "max_v: 2.0 m/s is outside the range the policy trained on..."
        print(f"error: ~{e}".splitlines()[0], file=sys.stderr)
        return 2
    topics = rospy.get_param("~neighbors", [])
    if isinstance(topics, str):  # "a,b" or a single topic
        topics = [t.strip() for t in topics.split(",") if t.strip()]
    if not isinstance(topics, list) or not all(isinstance(t, str) and t for t in topics):
        print(f"error: ~neighbors: {topics!r} is not a list of Odometry topics", file=sys.stderr)
        return 2
    if topics and not policy.meta["observation"].get("num_neighbors") and dodge is None:
        print(
            f"error: ~neighbors: the policy {spec} observes no neighbours: leave it unset "
            "(or set ~dodge, which dodges them)",
            file=sys.stderr,
        )
        return 2
    others_radius = (
        runner.builder.radius if num["neighbor_radius"] is None else num["neighbor_radius"]
    )
    if not others_radius > 0:
        print(f"error: ~neighbor_radius: must be > 0 m, got {others_radius}", file=sys.stderr)
        return 2
    try:
        tracks = Tracks(num["track_timeout"])
    except ValueError as e:  # "track_timeout: must be > 0 s, got 0"
        print(f"error: ~{e}", file=sys.stderr)
        return 2
    rospy.loginfo("jaxnav policy: %s (~policy %s)", path, spec)  # the default is a name
    progress_args = {}
    for name, default in (("radius", PROGRESS_RADIUS), ("timeout", PROGRESS_TIMEOUT)):
        value = rospy.get_param(f"~progress_{name}", default)
        try:
            progress_args[name] = float(value)
        except (TypeError, ValueError):
            print(f"error: ~progress_{name}: {value!r} is not a number", file=sys.stderr)
            return 2
    try:  # timeout 0 turns the check off
        progress = ProgressChecker(**progress_args) if progress_args["timeout"] != 0 else None
    except ValueError as e:  # "radius: must be > 0 m, got -1.0"
        print(f"error: ~progress_{e}", file=sys.stderr)
        return 2
    scan_timeout = float(rospy.get_param("~scan_timeout", 0.5))
    lock = threading.Lock()  # callbacks and the timer run on different threads
    latest: dict = {"scan": None, "scan_t": 0.0, "pose": None, "vel": None, "goal": None}
    frames = {"odom": "", "goal": "", "plan": ""}
    rate = RateMonitor(1.0 / runner.dt)

    def on_scan(m: LaserScan) -> None:
        beams = runner.scan(m.ranges, m.angle_min, m.angle_increment, m.range_min, m.range_max)
        with lock:
            latest["scan"], latest["scan_t"] = beams, rospy.get_time()

    def on_odom(m: Odometry) -> None:
        q = m.pose.pose.orientation
        pose = (
            m.pose.pose.position.x,
            m.pose.pose.position.y,
            yaw_of_quaternion(q.x, q.y, q.z, q.w),
        )
        with lock:
            latest["pose"] = pose
            tw = m.twist.twist
            latest["vel"] = velocity_from_twist(
                runner.kinematics, tw.linear.x, tw.linear.y, tw.angular.z
            )
        frames["odom"] = m.header.frame_id

    def on_goal(m: PoseStamped) -> None:
        with lock:
            latest["goal"] = (m.pose.position.x, m.pose.position.y)
            runner.reset()  # a new run: fresh frame stack and previous action
            if progress is not None:
                progress.reset()
        frames["goal"] = m.header.frame_id

    def on_plan(m: Path) -> None:
        xy = [(p.pose.position.x, p.pose.position.y) for p in m.poses]
        with lock:
            runner.set_plan(xy or None)  # an empty plan: the planner found none
        frames["plan"] = m.header.frame_id

    def on_neighbor(topic: str):
        def cb(m: Odometry) -> None:
            q, p, tw = m.pose.pose.orientation, m.pose.pose.position, m.twist.twist
            yaw = yaw_of_quaternion(q.x, q.y, q.z, q.w)
            track = track_from_odometry(p.x, p.y, yaw, tw.linear.x, tw.linear.y, others_radius)
            with lock:
                tracks.update(topic, rospy.get_time(), track)

        return cb

    cmd_topic = rospy.get_param("~cmd_topic", "cmd_vel")
    pub = rospy.Publisher(cmd_topic, Twist, queue_size=1)

    def publish(v: float, w: float) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = twist_from_command(runner.kinematics, v, w)
        pub.publish(msg)

    def tick(_event) -> None:
        now = rospy.get_time()
        warning = rate.tick(now)
        if warning:
            rospy.logwarn_throttle(10.0, warning)
        with lock:
            if latest["pose"] is None or latest["goal"] is None or latest["scan"] is None:
                return
            if now - latest["scan_t"] > scan_timeout:
                rospy.logwarn_throttle(2.0, f"no scan for {now - latest['scan_t']:.2f} s: stop")
                publish(0.0, 0.0)
                return
            pose, goal = latest["pose"], latest["goal"]
            others = tracks.fresh(now) if topics else None
            quiet = tracks.stale(now)
            cmd = runner.step(latest["scan"], pose, latest["vel"], goal, others)
            stuck = progress is not None and progress.check(now, pose[:2], not cmd.at_goal)
        if quiet:
            rospy.logwarn_throttle(
                10.0, f"no odometry for over {tracks.timeout} s from {', '.join(quiet)}: dropped"
            )
        if stuck:
            far = math.hypot(goal[0] - pose[0], goal[1] - pose[1])
            rospy.logwarn_throttle(10.0, progress.message(far))
        for what in ("goal", "plan"):
            if frames[what] and frames["odom"] and frames[what] != frames["odom"]:
                rospy.logwarn_throttle(
                    10.0,
                    f"{what} frame {frames[what]!r} is not the odometry frame "
                    f"{frames['odom']!r} (the {what} is used as if it were in the odometry "
                    "frame)",
                )
        if cmd.reason:
            rospy.logwarn_throttle(2.0, cmd.reason)
        publish(cmd.v, cmd.w)

    rospy.Subscriber(rospy.get_param("~scan_topic", "scan"), LaserScan, on_scan, queue_size=1)
    rospy.Subscriber(rospy.get_param("~odom_topic", "odom"), Odometry, on_odom, queue_size=1)
    rospy.Subscriber(
        rospy.get_param("~goal_topic", "move_base_simple/goal"), PoseStamped, on_goal, queue_size=1
    )
    for topic in topics:
        rospy.Subscriber(topic, Odometry, on_neighbor(topic), queue_size=1)
    if plan_topic:
        rospy.Subscriber(plan_topic, Path, on_plan, queue_size=1)
    rospy.on_shutdown(lambda: publish(0.0, 0.0))
    rospy.Timer(rospy.Duration(runner.dt), tick)
    rospy.loginfo(f"jaxnav policy {spec} at {1 / runner.dt:.1f} Hz -> {pub.resolved_name}")
    rospy.spin()
    return 0


if __name__ == "__main__":
    sys.exit(main())
