"""The ROS 1 policy node and safety monitor against a real roscore (Debian's ros-core,
python3-rospy), driven by tests/ros1_driver.py; the expected commands come from
jaxnav.deploy run here on the same inputs."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import socket
import subprocess
import time
import xmlrpc.client
from pathlib import Path

import numpy as np
import pytest

from jaxnav.deploy import ObservationBuilder, load_policy, shield

ROOT = Path(__file__).resolve().parents[1]
ROSPY_PYTHON = "/usr/bin/python3"  # Debian's rospy lives in the system interpreter
SPEED = 2.0  # sim time runs at twice wall speed: the nodes must follow /clock


def _ros_missing() -> str:
    if shutil.which("roscore") is None:
        return "roscore not found (apt-get install ros-core python3-rospy; .ci/run does)"
    probe = (
        "import rospy, numpy, sensor_msgs.msg, nav_msgs.msg, geometry_msgs.msg, "
        "rosgraph_msgs.msg, jaxnav.deploy"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if (
        not Path(ROSPY_PYTHON).exists()
        or subprocess.run([ROSPY_PYTHON, "-c", probe], env=env, capture_output=True).returncode
    ):
        return f"rospy, numpy or the message packages not importable under {ROSPY_PYTHON}"
    return ""


MISSING = _ros_missing()
pytestmark = pytest.mark.skipif(bool(MISSING), reason=MISSING or "ROS 1 present")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def roscore(tmp_path_factory):
    """A roscore on a free loopback port with /use_sim_time set; yields the node env."""
    port = _free_port()
    home = tmp_path_factory.mktemp("ros_home")
    env = dict(
        os.environ,
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_IP="127.0.0.1",
        ROS_HOME=str(home),
        ROS_LOG_DIR=str(home / "log"),
        PYTHONPATH=str(ROOT),
    )
    env.pop("ROS_HOSTNAME", None)
    proc = subprocess.Popen(
        ["roscore", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    master = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"])
    deadline = time.monotonic() + 30.0  # a busy 2-core machine starts it in 2-5 s
    while True:
        try:
            master.setParam("/pytest", "/use_sim_time", True)
            break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            os.killpg(proc.pid, 15)
            pytest.fail("roscore did not come up within 30 s")
        time.sleep(0.1)
    yield env
    os.killpg(proc.pid, 15)
    proc.wait(10)


def _node(env, script, *args, log=None):
    return subprocess.Popen(
        [ROSPY_PYTHON, str(ROOT / "scripts" / script), *args],
        env=env,
        stdout=log or subprocess.DEVNULL,
        stderr=subprocess.STDOUT if log else subprocess.DEVNULL,
        start_new_session=True,
    )


def _stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, 2)  # SIGINT: rospy shuts down cleanly
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait()


N = 360
CLEAR = [2.0] * N
NEAR = list(CLEAR)
NEAR[N // 2] = 0.13  # straight ahead (angle_min -pi): inside the monitor's 0.15 m
SCAN = {"angle_min": -math.pi, "angle_increment": 2 * math.pi / N, "range_min": 0.12}
SCAN["range_max"] = 3.5
POSE, VEL, GOAL = [0.5, -0.25, 0.3], [0.1, 0.2], [2.5, 1.0]


def _expected(policy_path, count):
    """The policy node's first ``count`` commands after the goal, by jaxnav.deploy."""
    policy = load_policy(policy_path)
    builder = ObservationBuilder(policy.meta)
    scan = builder.scan_from_laserscan(
        CLEAR, SCAN["angle_min"], SCAN["angle_increment"], SCAN["range_min"], SCAN["range_max"]
    )
    r = policy.meta["robot"]
    out = []
    for _ in range(count):
        obs = builder.build(scan, builder.goal_in_robot_frame(POSE, GOAL), VEL)
        v, w = policy.command(obs)
        builder.record_action(policy.act(obs))
        res = shield(v, w, scan, builder.beam_angles, r["min_v"], r["max_v"][1], r["max_w"])
        out.append((res.v, res.w))
    return np.asarray(out)


def _drive(roscore, tmp_path, cfg, nodes):
    """Start ``nodes`` [(script, args...)], run tests/ros1_driver.py with ``cfg``, stop
    the nodes. Returns the phases' start times and ``between(topic, t0, t1)``: the
    messages recorded on a topic in [t0, t1) of sim time, (n, 4) sim t, wall t, two
    command components."""
    (tmp_path / "cfg.json").write_text(json.dumps(cfg))
    log = open(tmp_path / "nodes.log", "w")
    procs = [_node(roscore, script, *args, log=log) for script, *args in nodes]
    try:
        driver = subprocess.run(
            [
                ROSPY_PYTHON,
                str(ROOT / "tests" / "ros1_driver.py"),
                *(str(tmp_path / n) for n in ("cfg.json", "out.json")),
            ],
            env=roscore,
            capture_output=True,
            text=True,
            timeout=90,
        )
    finally:
        for proc in procs:
            _stop(proc)
        log.close()
    assert driver.returncode == 0, driver.stderr[-2000:] + (tmp_path / "nodes.log").read_text()
    rec = json.loads((tmp_path / "out.json").read_text())
    msgs = rec["messages"]

    def between(topic, t0, t1):
        return np.asarray(
            [m[1:] for m in msgs if m[0] == topic and t0 <= m[1] < t1], float
        ).reshape(-1, 4)

    return rec["phases"], between


def _cfg(**over) -> dict:
    """The driver's config: this scan, pose, velocity and goal unless ``over`` says."""
    return {
        **SCAN,
        "speed": SPEED,
        "t0": 100.0,
        "pose": POSE,
        "vel": VEL,
        "goal": GOAL,
        "connect_timeout": 40.0,
        "scans": {"clear": CLEAR},
        "phases": [["clear", 3.0, "clear"]],
        **over,
    }


def _runner_commands(runner, count, pose, vel, goal, others=None) -> np.ndarray:
    """(count, 2) the commands ``runner`` sends on ``count`` ticks of the clear scan."""
    scan = runner.scan(
        CLEAR, SCAN["angle_min"], SCAN["angle_increment"], SCAN["range_min"], SCAN["range_max"]
    )
    out = []
    for _ in range(count):
        c = runner.step(scan, pose, vel, goal, others)
        out.append((c.v, c.w))
    return np.asarray(out)


def test_policy_node_and_monitor_on_a_real_master(roscore, tiny_policy, tmp_path):
    cfg = _cfg(
        scans={"clear": CLEAR, "near": NEAR},
        # (name, sim seconds, scan): the obstacle comes, goes, then the scan stops
        phases=[["clear", 3.0, "clear"], ["near", 1.5, "near"], ["after", 1.0, "clear"]]
        + [["silent", 1.5, None]],
    )
    # launch order as on the robot: the monitor first, then the policy
    nodes = [
        ("ros1_safety_monitor.py", "scan:=/scan_raw"),
        (
            "ros1_policy_node.py",
            f"_policy:={tiny_policy}",
            "_scan_topic:=/scan_raw",
            "_progress_timeout:=2.0",  # the driver's odometry never moves
        ),
    ]
    ph, between = _drive(roscore, tmp_path, cfg, nodes)

    # 1. the policy's commands, in order, are jaxnav.deploy's on the same inputs
    cmd = between("cmd", ph["goal"], ph["near"])
    assert len(cmd) >= 10, cmd
    want = _expected(tiny_policy, len(cmd))
    np.testing.assert_allclose(cmd[:, 2:], want, atol=1e-5)
    assert np.abs(want[:, 0]).max() > 1e-3  # a real forward command, relayed below
    # the monitor relays them unchanged while the way is clear
    safe = between("safe", ph["goal"] + 0.3, ph["near"])
    assert len(safe) >= 8
    gap = np.abs(safe[:, None, 2:] - want[None]).max(-1).min(-1)  # to the nearest command
    assert gap.max() < 1e-5, gap
    # 2. the timer runs on /clock: 0.2 s of sim time apart, 0.1 s of wall time at 2x
    dt = float(load_policy(tiny_policy).meta["action"]["dt"])
    assert abs(np.diff(cmd[:, 0]).mean() - dt) < 0.1 * dt
    assert abs(np.diff(cmd[:, 1]).mean() - dt / SPEED) < 0.3 * dt / SPEED
    # 3. an obstacle 0.13 m ahead: zero out of the monitor, and the node's own shield
    #    (0.2 m) already cut forward motion
    safe = between("safe", ph["near"] + 0.3, ph["after"])
    assert len(safe) >= 5 and not safe[:, 2:].any()
    assert not between("cmd", ph["near"] + 0.3, ph["after"])[:, 2].any()
    # cleared again: commands pass
    assert between("safe", ph["after"] + 0.3, ph["silent"])[:, 2].max() > 1e-3
    # 4. the scan stops: after the 0.5 s timeout both send zero
    for topic in ("safe", "cmd"):
        late = between(topic, ph["silent"] + 0.8, ph["end"])
        assert len(late) >= 2 and not late[:, 2:].any(), topic
    # 5. the odometry stood still for over 2 s of sim time, 2.36 m from the goal
    assert (
        "no progress: moved less than 0.5 m in 2 s, 2.36 m from the goal"
        in (tmp_path / "nodes.log").read_text()
    )


def test_policy_node_tracks_the_neighbours_it_is_given(roscore, tmp_path):
    """multirobot-anyn on a real master with another robot's odometry on /r2/odom
    (``~neighbors``): its commands are jaxnav.deploy's PolicyRunner's with that track,
    and differ from those without it."""
    from jaxnav.deploy import PolicyRunner, track_from_odometry

    pose, vel, goal = [0.5, -0.25, 0.3], [0.2, 0.1], [3.5, 0.5]
    other = {"topic": "/r2/odom", "pose": [1.6, 0.2, 1.0], "twist": [-0.4, 0.1, 0.0]}
    cfg = _cfg(pose=pose, vel=vel, goal=goal, holonomic=True, monitor=False, neighbors=[other])
    nodes = [
        (
            "ros1_policy_node.py",
            "_policy:=multirobot-anyn",
            "_scan_topic:=/scan_raw",
            "_neighbors:=[/r2/odom]",
            "_neighbor_radius:=0.4",
            "_radius:=0.3",
            "_max_v:=1.0",
        )
    ]
    ph, between = _drive(roscore, tmp_path, cfg, nodes)
    cmd = between("cmd", ph["goal"], ph["end"])
    assert len(cmd) >= 10, cmd

    def expected(others):
        runner = PolicyRunner(load_policy("multirobot-anyn"), radius=0.3, max_v=1.0)
        return _runner_commands(runner, len(cmd), pose, vel, goal, others)

    track = np.asarray([track_from_odometry(*other["pose"], *other["twist"][:2], 0.4)])
    want = expected(track)
    np.testing.assert_allclose(cmd[:, 2:], want, atol=1e-5)
    assert np.abs(want - expected(None)).max() > 1e-2  # the track changes the commands


def test_policy_node_follows_the_plan_it_is_given(roscore, tmp_path):
    """turtlebot3-generalist on a real master with a global plan on /plan
    (``~plan_topic``): its commands are PolicyRunner's with that route and plan, and
    differ from those steering to the goal itself."""
    from jaxnav.deploy import PolicyRunner

    # the plan leaves to the left and comes back: the carrot lies off the goal's bearing
    plan = [POSE[:2], [0.5, 1.5], [2.5, 1.5], GOAL]
    cfg = _cfg(plan=plan, monitor=False)
    # a node name of its own: the other tests' private parameters outlive their nodes
    node = ("ros1_policy_node.py", "__name:=jaxnav_route", "_scan_topic:=/scan_raw")
    ph, between = _drive(roscore, tmp_path, cfg, [(*node, "_plan_topic:=/plan", "_lookahead:=1.2")])
    cmd = between("cmd", ph["goal"], ph["end"])
    assert len(cmd) >= 10, cmd

    def expected(route):
        runner = PolicyRunner(load_policy("turtlebot3-generalist"), route=route)
        if route is not None:
            runner.set_plan(np.asarray(plan))
        return _runner_commands(runner, len(cmd), POSE, VEL, GOAL)

    # the policy's own route setting (pursue included) with the node's lookahead
    want = expected(dataclasses.replace(load_policy("turtlebot3-generalist").route, lookahead=1.2))
    np.testing.assert_allclose(cmd[:, 2:], want, atol=1e-5)
    assert np.abs(want - expected(None)).max() > 1e-2  # the plan changes the commands


def test_policy_node_dodges_the_tracks_it_is_given(roscore, tmp_path):
    """turtlebot3-generalist with ``~dodge`` on a real master, another robot coming
    head-on on /r2/odom: its commands are PolicyRunner's with the dodge and that track,
    and differ from the policy's own."""
    from jaxnav.deploy import DodgeSpec, PolicyRunner, track_from_odometry

    yaw = POSE[2]
    ahead = [POSE[0] + 1.5 * math.cos(yaw), POSE[1] + 1.5 * math.sin(yaw), yaw + math.pi]
    other = {"topic": "/r2/odom", "pose": ahead, "twist": [0.8, 0.0, 0.0]}
    cfg = _cfg(monitor=False, neighbors=[other])
    node = ("ros1_policy_node.py", "__name:=jaxnav_dodge", "_scan_topic:=/scan_raw")
    args = ("_dodge:=true", "_neighbors:=[/r2/odom]", "_neighbor_radius:=0.25")
    ph, between = _drive(roscore, tmp_path, cfg, [(*node, *args)])
    cmd = between("cmd", ph["goal"], ph["end"])
    assert len(cmd) >= 10, cmd
    policy = load_policy("turtlebot3-generalist")
    track = np.asarray([track_from_odometry(*other["pose"], *other["twist"][:2], 0.25)])
    runner = PolicyRunner(policy, route=None, dodge=DodgeSpec())
    want = _runner_commands(runner, len(cmd), POSE, VEL, GOAL, track)
    np.testing.assert_allclose(cmd[:, 2:], want, atol=1e-5)
    plain = _runner_commands(PolicyRunner(policy, route=None), len(cmd), POSE, VEL, GOAL)
    assert np.abs(want - plain).max() > 1e-2  # the dodge changes the commands


@pytest.mark.parametrize(
    "arg, words",
    [
        ("_policy:=no_such_policy", ("~policy", "'no_such_policy'", "policy.npz")),
        ("_limit_from:=cmd", ("~limit_from", "'cmd'", "odometry or command")),
        ("_progress_radius:=-1", ("~progress_radius", "must be > 0 m", "-1")),
        ("_max_v:=9", ("~max_v", "9.0 m/s is outside the range the policy trained on")),
        ("_stop_distance:=near", ("~stop_distance", "'near'", "not a number")),
        ("_neighbors:=[/r2/odom]", ("~neighbors", "observes no neighbours", "leave it unset")),
        ("_lookahead:=-1", ("~lookahead", "positive number of metres", "-1.0")),
        ("_plan_margin:=-0.1", ("~plan_margin: plan_margin must be >= 0 m", "-0.1")),
        ("_rotate:=0", ("~rotate: rotate must be > 0 degrees", "inf: never")),
        ("_plan_deviation:=-1", ("~plan_deviation: plan_deviation must be > 0 m", "-1.0")),
        ("_dodge:=maybe", ("~dodge: expected on, off or HORIZON[:SWITCH]", "'maybe'")),
    ],
)
def test_bad_parameter_is_one_line_and_exit_2(roscore, arg, words):
    i = arg.split(":=")[0]
    proc = subprocess.run(
        # a node name per case: private parameters outlive their node on the master
        [ROSPY_PYTHON, str(ROOT / "scripts" / "ros1_policy_node.py"), arg, f"__name:=bad{i}"],
        env=roscore,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), lines
