"""python -m jaxnav.bag on small ROS 1 and ROS 2 bags written here with rosbags, along
known trajectories; every number is checked against its hand-computed value."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="the bag tools need rosbags: pip install 'jaxnav[ros]'")

from jaxnav.bag.cli import main  # noqa: E402
from jaxnav.bag.reader import Bag  # noqa: E402
from jaxnav.bag.writer import BagWriter  # noqa: E402
from jaxnav.config import ConfigError  # noqa: E402

N = 360  # beams over the full circle, beam k at -pi + k * 2 pi / N (k = 180 straight ahead)
INC = 2 * math.pi / N
RMIN, RMAX = 0.12, 3.5
R = 0.105  # the default robot radius


def _write(path, odom, scans=(), cmds=(), goals=(), rmin=RMIN):
    """odom: (t, x, y, yaw, vx, w); scans: (t, ranges); cmds: (t, v, w); goals: (t, x, y)."""
    with BagWriter(path) as w:
        for t, x, y in goals:
            w.write_pose("/move_base_simple/goal", t, "odom", x, y)
        for t, x, y, yaw, vx, om in odom:
            w.write_odometry("/odom", t, "odom", "base_link", x, y, yaw, vx, 0.0, om)
        for t, ranges in scans:
            w.write_scan("/scan", t, "base_scan", ranges, -math.pi, INC, rmin, RMAX)
        for t, v, om in cmds:
            w.write_twist("/cmd_vel", t, v, 0.0, om)
    return path


def _free(front=math.inf):
    r = np.full(N, np.inf)
    r[N // 2] = front
    return r


def _straight(t_end=10.0, speed=0.2, hz=10):
    ts = np.arange(int(round(t_end * hz)) + 1) / hz
    return [(1.0 + t, speed * t, 0.0, 0.0, speed, 0.0) for t in ts]


@pytest.fixture(params=["ros1", "ros2"])
def fmt(request):
    return request.param


def _name(tmp_path, fmt, stem="run"):
    return tmp_path / (f"{stem}.bag" if fmt == "ros1" else stem)


def _metrics(path, *extra):
    out = path.parent / f"{path.name}.json"
    main(["metrics", str(path), "--out", str(out), *extra])
    return json.loads(out.read_text())["metrics"]


def test_straight_line_metrics(tmp_path, fmt):
    # 2 m at 0.2 m/s, one return 1 m ahead all along
    scans = [(1.0 + 0.2 * k, _free(1.0)) for k in range(51)]
    m = _metrics(_write(_name(tmp_path, fmt), _straight(), scans))
    assert m["path_length"] == pytest.approx(2.0, abs=1e-9)
    assert m["sharp_turns_per_10m"] == 0.0
    assert m["velocity_fluctuation"] == pytest.approx(0.0, abs=1e-12)
    assert m["near_miss_frames"] == 0.0 and m["near_miss_rate"] == 0.0
    assert m["min_clearance"] == pytest.approx(1.0 - R, abs=1e-6)  # float32 ranges
    assert m["min_range"] == pytest.approx(1.0, abs=1e-6)
    assert (m["odom_messages"], m["scan_frames"], m["duration_s"]) == (101, 51, pytest.approx(10))


def test_velocity_fluctuation_of_alternating_speeds(tmp_path):
    # measured speeds 0.1, 0.3, 0.1, ... over the steps (the last message only ends the path):
    # mean 0.2, std 0.1 -> 0.5
    odom = [(1 + 0.1 * k, 0.02 * k, 0.0, 0.0, 0.1 if k % 2 == 0 else 0.3, 0.0) for k in range(21)]
    odom[-1] = (*odom[-1][:4], 5.0, 0.0)  # ignored
    m = _metrics(_write(tmp_path / "v.bag", odom), "--scan", "")
    assert m["velocity_fluctuation"] == pytest.approx(0.5, abs=1e-12)
    assert "near_miss_frames" not in m


def _arc_path(turn_sign=1.0):
    """2 m along x, a 90 degree arc of radius 0.5 m (90 chords), 2 m along +-y."""
    pts = [(x, 0.0) for x in np.linspace(0.0, 2.0, 21)]
    for k in range(1, 91):
        a = math.radians(k)
        pts.append((2.0 + 0.5 * math.sin(a), turn_sign * 0.5 * (1 - math.cos(a))))
    pts += [(2.5, turn_sign * (0.5 + s)) for s in np.linspace(0.1, 2.0, 20)]
    length = 4.0 + 90 * 2 * 0.5 * math.sin(math.radians(0.5))
    return np.asarray(pts), length


def test_one_known_turn(tmp_path, fmt):
    pts, length = _arc_path()
    odom = [(1 + 0.1 * k, x, y, 0.0, 0.2, 0.0) for k, (x, y) in enumerate(pts)]
    m = _metrics(_write(_name(tmp_path, fmt), odom), "--scan", "")
    assert m["path_length"] == pytest.approx(length, abs=1e-9)
    assert m["sharp_turns_per_10m"] == pytest.approx(10.0 / length, abs=1e-9)


def test_zigzag_counts_each_corner(tmp_path):
    # corners of +-90 degrees every 1 m: 4 sharp turns over 5 m
    corners = np.array([(0, 0), (1, 0), (1, 1), (2, 1), (2, 2), (3, 2)], float)
    pts = np.concatenate([np.linspace(a, b, 11)[:-1] for a, b in zip(corners[:-1], corners[1:])])
    pts = np.concatenate([pts, corners[-1:]])
    odom = [(1 + 0.1 * k, x, y, 0.0, 0.1, 0.0) for k, (x, y) in enumerate(pts)]
    m = _metrics(_write(tmp_path / "z.bag", odom), "--scan", "")
    assert m["path_length"] == pytest.approx(5.0, abs=1e-9)
    assert m["sharp_turns_per_10m"] == pytest.approx(10.0 * 4 / 5.0, abs=1e-9)


NEAREST = [1.0, 0.8, 0.5, 0.3, 0.14, 0.12, 0.2, 0.5]


def test_near_miss_frames_and_min_clearance(tmp_path, fmt):
    scans = [(1.0 + 0.2 * k, _free(r)) for k, r in enumerate(NEAREST)]
    m = _metrics(_write(_name(tmp_path, fmt), _straight(2.0), scans))
    assert m["near_miss_frames"] == 2.0  # 0.14 and 0.12 are under 0.15 m
    assert m["near_miss_rate"] == pytest.approx(2 / len(NEAREST))
    assert m["min_clearance"] == pytest.approx(0.12 - R, abs=1e-6)
    m = _metrics(tmp_path / _name(tmp_path, fmt).name, "--radius", "0.2")
    assert m["min_clearance"] == pytest.approx(0.12 - 0.2, abs=1e-6)


def test_rep117_readings_in_the_metrics(tmp_path):
    # 0 and values under range_min are "no data", NaN an error: none is a near miss;
    # -inf is "closer than range_min": range 0, a near miss and overlap
    bad = _free(1.0)
    bad[[10, 20, 30]] = (0.0, 0.05, np.nan)
    scans = [(1.0, bad), (1.2, _free(1.0)), (1.4, _free(-np.inf))]
    m = _metrics(_write(tmp_path / "rep117.bag", _straight(1.0), scans))
    assert m["near_miss_frames"] == 1.0
    assert m["min_clearance"] == pytest.approx(-R)


def test_path_against_astar_on_a_map(tmp_path):
    from jaxnav.scenarios.map_file import OccupancyMap, save_map

    occ = np.zeros((80, 80), bool)  # 4 x 4 m, free
    save_map(OccupancyMap(occ, np.zeros_like(occ), 0.05, (0.0, 0.0, 0.0)), tmp_path / "m.yaml")
    # an L from (1, 1) to (3, 3): 4 m; A* sees the goal: the straight line 2 sqrt(2) m
    pts = [(1 + 0.1 * k, 1.0) for k in range(21)] + [(3.0, 1 + 0.1 * k) for k in range(1, 21)]
    odom = [(1 + 0.1 * k, x, y, 0.0, 0.2, 0.0) for k, (x, y) in enumerate(pts)]
    m = _metrics(_write(tmp_path / "l.bag", odom), "--scan", "", "--map", str(tmp_path / "m.yaml"))
    assert m["astar_length"] == pytest.approx(2 * math.sqrt(2), abs=1e-9)
    assert m["path_ratio_astar"] == pytest.approx(4.0 / (2 * math.sqrt(2)), abs=1e-9)


# -- failures ------------------------------------------------------------------------------
WALL_X = 1.0  # a wall x = 1 m, |y| <= 1 m, the robot driving at it along y = 0


def _wall_scan(x):
    a = -math.pi + INC * np.arange(N)
    with np.errstate(divide="ignore"):
        d = (WALL_X - x) / np.cos(a)
    hit = (np.cos(a) > 0) & (np.abs(d * np.sin(a)) <= 1.0)
    return np.where(hit, d, np.inf)


def _approach(tmp_path, fmt, goal=(3.0, 0.5)):
    # 5 Hz, 0.04 m per scan: x = 0.84 (0.16 m: no), 0.88 (0.12 m: near miss), then stop
    xs = [0.04 * k for k in range(23)] + [0.88] * 3
    odom = [(1 + 0.2 * k, x, 0.0, 0.0, 0.2 if k < 22 else 0.0, 0.0) for k, x in enumerate(xs)]
    scans = [(1 + 0.2 * k + 0.01, _wall_scan(x)) for k, x in enumerate(xs)]
    return _write(_name(tmp_path, fmt), odom, scans, goals=[(0.5, *goal)]), xs


def test_failures_write_fragile_states_the_failure_bank_loads(tmp_path, fmt):
    import jaxnav
    from jaxnav.eval.failures import failure_bank, load_failures
    from jaxnav.scenarios import spec_of

    bag, xs = _approach(tmp_path, fmt)
    cfg = tmp_path / "train.yaml"
    cfg.write_text(
        "env:\n  scenario:\n    max_segments: 6\n    max_circles: 2\n    num_circles: [0, 2]\n"
    )
    out = tmp_path / "failures.npz"
    main(["failures", str(bag), "--config", str(cfg), "--out", str(out)])
    (group,) = load_failures(out)
    # one event: the scans at x = 0.88 (0.12 m, three of them: one run); the fragile states
    # are the scans of the second before its first (t = 5.41 s): x = 0.68 ... 0.88
    np.testing.assert_array_equal(group.episode, np.arange(17, 23))
    world, agents, peds = group.initial
    np.testing.assert_allclose(agents.pos[:, 0, 0], np.asarray(xs[17:23]), atol=1e-6)
    # (v, omega) of the odometry: 0.2 m/s until the stop at x = 0.88
    np.testing.assert_allclose(agents.vel[:, 0], [[0.2, 0.0]] * 5 + [[0.0, 0.0]], atol=1e-6)
    np.testing.assert_allclose(agents.goal[:, 0], [[3.0, 0.5]] * 6)
    np.testing.assert_allclose(agents.radius, R, atol=1e-7)
    np.testing.assert_allclose(agents.max_v, 0.22, atol=1e-7)  # the TurtleBot3 preset's
    # the wall, rebuilt: one segment on x = 1 (its returns are colinear)
    assert world.segment_mask.sum(axis=1).tolist() == [1] * 6
    seg = world.segments[0, 0]
    np.testing.assert_allclose(seg[[0, 2]], [WALL_X, WALL_X], atol=1e-5)
    assert abs(seg[1]) > 0.9 and abs(seg[3]) > 0.9 and seg[1] * seg[3] < 0
    env = jaxnav.load_config(str(cfg), []).env
    bank = failure_bank(str(out), spec_of(env), 1)
    assert bank[0].segments.shape == (6, 6, 4) and bank[1].pos.shape == (6, 1, 2)


def test_fragile_world_casts_the_recorded_scan(tmp_path):
    from jaxnav.eval.failures import load_failures
    from jaxnav.sim.raycast import cast_rays

    bag, xs = _approach(tmp_path, "ros1")
    out = tmp_path / "f.npz"
    main(["failures", str(bag), "--out", str(out)])
    world, agents, _ = load_failures(out)[0].initial
    a = -math.pi + INC * np.arange(N)
    for i in (0, 5):
        got = np.asarray(
            cast_rays(
                agents.pos[i, 0],
                a,
                world.segments[i],
                world.circles[i],
                RMAX,
                world.segment_mask[i],
                world.circle_mask[i],
            )
        )
        want = np.minimum(_wall_scan(xs[17 + i]), RMAX)
        np.testing.assert_allclose(got, want, atol=1e-4)


def test_failures_without_events_write_nothing(tmp_path, capsys):
    bag = _write(tmp_path / "clear.bag", _straight(1.0), [(1.0, _free(1.0))])
    main(["failures", str(bag), "--out", str(tmp_path / "f.npz")])
    assert "nothing written" in capsys.readouterr().out and not (tmp_path / "f.npz").exists()


def test_collision_is_told_from_near_miss(tmp_path):
    from jaxnav.bag.failures import find_events

    # a sensor that sees down to 0.05 m: returns under the 0.105 m radius are contact
    scans = [(1.0 + 0.2 * k, _free(r)) for k, r in enumerate([0.5, 0.14, 0.3, 0.1, 0.09, 0.5])]
    with Bag(_write(tmp_path / "c.bag", _straight(1.0), scans, rmin=0.05)) as b:
        events = find_events(b.read_scans())
    assert [(e.first, e.last, e.kind) for e in events] == [
        (1, 1, "near_miss"),
        (3, 4, "collision"),
    ]
    assert events[1].nearest == pytest.approx(0.09, abs=1e-6)


# -- replay --------------------------------------------------------------------------------
def test_replay_matches_deploy_and_reports_the_recorded_difference(tmp_path, fmt, tiny_policy):
    from jaxnav.deploy import ObservationBuilder, limit_acceleration, load_policy, shield

    policy = load_policy(tiny_policy)
    builder = ObservationBuilder(policy.meta)
    rob = policy.meta["robot"]
    goal = (2.0, 1.0)
    odom, scans, cmds, want = [], [], [], []
    for k in range(8):
        t = 1.0 + 0.2 * k
        pose, vel = (0.05 * k, 0.01 * k, 0.1 * k), (0.1, 0.05 * k)
        ranges = _free(1.5 - 0.1 * k)
        odom.append((t - 0.05, *pose, *vel))
        scans.append((t, ranges))
        beams = builder.scan_from_laserscan(ranges, -math.pi, INC, RMIN, RMAX)
        obs = builder.build(beams, builder.goal_in_robot_frame(pose, goal), vel)
        v, w = policy.command(obs)
        builder.record_action(policy.act(obs))
        acc = (rob["max_acc_v"], rob["max_acc_w"])
        v, w = limit_acceleration((float(v), float(w)), vel, "diff", 0.2, *acc)
        res = shield(v, w, beams, builder.beam_angles, rob["min_v"], rob["max_v"][1], rob["max_w"])
        want.append((res.v, res.w))
        cmds.append((t + 0.02, res.v + (0.05 if k == 3 else 0.0), res.w))
    bag = _write(_name(tmp_path, fmt), odom, scans, cmds, goals=[(0.5, *goal)])
    out, plot = tmp_path / "replay.json", tmp_path / "replay.png"
    main(["replay", str(bag), "--policy", str(tiny_policy), "--out", str(out), "--plot", str(plot)])
    r = json.loads(out.read_text())
    np.testing.assert_allclose(r["policy_cmd"], want, atol=1e-6)
    err = np.asarray(r["policy_cmd"]) - np.asarray(r["recorded_cmd"])
    want_err = np.zeros((8, 2))
    want_err[3, 0] = -0.05
    np.testing.assert_allclose(err, want_err, atol=1e-6)
    s = r["summary"]
    assert (s["ticks"], s["compared"]) == (8, 8)
    assert s["v_max_abs"] == pytest.approx(0.05, abs=1e-6)
    assert s["v_mean_abs"] == pytest.approx(0.05 / 8, abs=1e-6)
    assert s["w_max_abs"] == pytest.approx(0.0, abs=1e-6)
    assert plot.stat().st_size > 10_000


# -- record-sim ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def recorded(tmp_path_factory, tiny_policy):
    from jaxnav.bag.record import simulate, write_episode

    ep = simulate(str(tiny_policy), seed=3, steps=12)
    d = tmp_path_factory.mktemp("record")
    main(
        [
            "record-sim",
            str(d / "sim.bag"),
            "--policy",
            str(tiny_policy),
            "--seed",
            "3",
            "--steps",
            "12",
        ]
    )
    write_episode(ep, d / "sim2")
    return ep, d / "sim.bag", d / "sim2"


@pytest.mark.parametrize("which", [1, 2])
def test_record_sim_reads_back(recorded, which):
    from rosbags.highlevel import AnyReader

    ep, *paths = recorded
    path = paths[which - 1]
    k = len(ep.t)
    dt = ep.t[1] - ep.t[0]
    with AnyReader([path]) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        assert types == {
            "/scan": "sensor_msgs/msg/LaserScan",
            "/odom": "nav_msgs/msg/Odometry",
            "/cmd_vel": "geometry_msgs/msg/Twist",
            "/tf": "tf2_msgs/msg/TFMessage",
            "/move_base_simple/goal": "geometry_msgs/msg/PoseStamped",
        }
        msgs: dict = {}
        for c, stamp, raw in r.messages():
            msgs.setdefault(c.topic, []).append((stamp, r.deserialize(raw, c.msgtype)))
    for topic in ("/scan", "/odom", "/cmd_vel", "/tf"):
        stamps = np.asarray([s for s, _ in msgs[topic]]) * 1e-9
        np.testing.assert_allclose(stamps, 1.0 + dt * np.arange(k), atol=1e-9)
    scan = [m for _, m in msgs["/scan"]]
    assert {m.header.frame_id for m in scan} == {"base_link"}
    sec = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in scan]
    np.testing.assert_allclose(sec, ep.t, atol=1e-9)
    got = np.asarray([np.asarray(m.ranges) for m in scan])
    np.testing.assert_allclose(np.minimum(got, ep.range_max), ep.scans, atol=1e-6)
    odom = [m for _, m in msgs["/odom"]]
    assert {(m.header.frame_id, m.child_frame_id) for m in odom} == {("odom", "base_link")}
    np.testing.assert_allclose([m.pose.pose.position.x for m in odom], ep.pos[:, 0], atol=1e-6)
    np.testing.assert_allclose([m.twist.twist.angular.z for m in odom], ep.vel[:, 1], atol=1e-6)
    tf = [m.transforms[0] for _, m in msgs["/tf"]]
    assert {(x.header.frame_id, x.child_frame_id) for x in tf} == {("odom", "base_link")}
    yaw = [2 * math.atan2(x.transform.rotation.z, x.transform.rotation.w) for x in tf]
    np.testing.assert_allclose(np.angle(np.exp(1j * np.asarray(yaw))), ep.theta, atol=1e-5)
    cmd = [(m.linear.x, m.angular.z) for _, m in msgs["/cmd_vel"]]
    np.testing.assert_allclose(cmd, ep.cmd, atol=1e-6)


def test_record_sim_replays_to_its_own_commands(recorded, tiny_policy, tmp_path):
    # the simulator's JAX policy and jaxnav.deploy's NumPy one on the recorded scans and
    # odometry agree: open-loop errors vanish wherever the shield did not act
    ep, path, _ = recorded
    out = tmp_path / "r.json"
    main(
        [
            "replay",
            str(path),
            "--policy",
            str(tiny_policy),
            "--out",
            str(out),
            "--stop-distance",
            "0",
        ]
    )
    r = json.loads(out.read_text())
    rob = json.loads(tiny_policy.with_suffix(".json").read_text())["robot"]
    steps = len(ep.t) - 1  # the last command only repeats
    err = (np.asarray(r["policy_cmd"]) - np.asarray(r["recorded_cmd"]))[:steps]
    np.testing.assert_allclose(err, 0.0, atol=2e-5)
    assert np.abs(np.asarray(r["policy_cmd"])[:steps, 0]).max() <= rob["max_v"][1] + 1e-6


def test_record_sim_opens_in_real_rosbag(recorded):
    import os
    import shutil

    if shutil.which("rosbag") is None:
        pytest.skip("Debian's python3-rosbag is not installed")
    code = (
        "import rosbag, sys, json; b = rosbag.Bag(sys.argv[1]); i = b.get_type_and_topic_info(); "
        "print(json.dumps({t: [v.msg_type, v.message_count] for t, v in i.topics.items()})); "
        "[m for m in b.read_messages()]"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    p = subprocess.run(
        ["/usr/bin/python3", "-c", code, str(recorded[1])], env=env, capture_output=True, text=True
    )
    assert p.returncode == 0, p.stderr
    k = len(recorded[0].t)
    assert json.loads(p.stdout) == {
        "/scan": ["sensor_msgs/LaserScan", k],
        "/odom": ["nav_msgs/Odometry", k],
        "/cmd_vel": ["geometry_msgs/Twist", k],
        "/tf": ["tf2_msgs/TFMessage", k],
        "/move_base_simple/goal": ["geometry_msgs/PoseStamped", 1],
    }


# -- bad input -----------------------------------------------------------------------------
def test_bad_input_is_one_line(tmp_path, tiny_policy):
    bag = _write(tmp_path / "b.bag", _straight(1.0), [(1.0, _free(1.0))])
    cases = [
        (["metrics", str(bag), "--odom", "/odometry"], "no topic /odometry.*/odom \\(nav_msgs"),
        (["metrics", str(bag), "--odom", "/scan"], "/scan is sensor_msgs/msg/LaserScan, expected"),
        (["metrics", str(tmp_path / "none.bag")], "no such bag"),
        (["replay", str(bag), "--policy", "no_such_policy"], "'no_such_policy'.*policy.npz"),
        (["metrics", str(bag), "--radius", "-1"], "--radius"),
    ]
    for argv, pattern in cases:
        with pytest.raises(ConfigError, match=pattern) as e:
            main(argv)
        assert "\n" not in str(e.value)
    (tmp_path / "junk.bag").write_text("not a bag")
    p = subprocess.run(
        [sys.executable, "-m", "jaxnav.bag", "metrics", str(tmp_path / "junk.bag")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.count("\n") == 1 and "not a readable ROS 1 .bag" in p.stderr
    p = subprocess.run([sys.executable, "-m", "jaxnav.bag", "nope"], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "invalid choice" in p.stderr


def test_window_keeps_the_scan_exactly_one_second_before(tmp_path):
    from jaxnav.bag.failures import fragile_states
    from jaxnav.config import EnvConfig

    scans = [(1.0 + 0.2 * k, _free(0.5 if k < 10 else 0.13)) for k in range(12)]
    with Bag(_write(tmp_path / "w.bag", _straight(3.0), scans)) as b:
        group, events, frames = fragile_states(b.read_scans(), b.read_odometry(), None, EnvConfig())
    assert [(e.first, e.last) for e in events] == [(10, 11)]
    assert frames == list(range(5, 11))  # t = 2.0 ... 3.0 s, both ends in
    np.testing.assert_allclose(group.initial[1].goal[:, 0], [[0.6, 0.0]] * 6)  # last odometry
