"""The robot-side pieces of jaxnav.deploy the ROS nodes stand on: the stop rule shared by
the shield and the safety monitor, LaserScan decoding, the control-rate check, the
policy resolver and one control step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxnav.deploy import (
    ObservationBuilder,
    PolicyFileError,
    PolicyRunner,
    ProgressChecker,
    RateMonitor,
    front_nearest,
    limit_acceleration,
    load_policy,
    resolve_policy,
    scan_readings,
    shield,
    too_close,
    twist_from_command,
    velocity_from_twist,
    yaw_of_quaternion,
)


def test_front_nearest_sector_edges_and_wrapping():
    ang = np.array([-math.pi / 6, math.pi / 6 + 1e-3, 2 * math.pi + 0.1, math.pi, 0.0])
    r = np.array([0.5, 0.1, 0.4, 0.05, np.nan])
    # -pi/6 is on the edge (inside), pi/6 + 1e-3 outside, 2 pi + 0.1 wraps to 0.1 (inside),
    # pi is behind; NaN is ignored
    assert front_nearest(r, ang) == 0.4
    assert front_nearest(r, ang, front_half_angle=math.pi) == 0.05
    assert front_nearest(np.array([np.nan]), np.array([0.0])) == math.inf
    assert front_nearest(np.array([np.inf]), np.array([0.0])) == math.inf


def test_stop_rule_is_strict_and_shared_with_the_shield():
    assert too_close(0.149, 0.15) and not too_close(0.15, 0.15)
    beams = np.linspace(-math.pi, math.pi, 36, endpoint=False)
    ranges = np.full(36, 3.0)
    ranges[18] = 0.2  # exactly at the threshold: passes
    assert not shield(0.2, 0.0, ranges, beams, 0.0, 0.22, 2.84).stopped
    ranges[18] = 0.1999
    assert shield(0.2, 0.0, ranges, beams, 0.0, 0.22, 2.84).stopped
    assert not shield(-0.1, 0.0, ranges, beams, -0.2, 0.22, 2.84).stopped  # reversing away


def test_scan_readings_decode_rep117():
    ang, m = scan_readings([1.0, 0.0, -np.inf, np.inf, 9.0, 0.05, np.nan], math.pi, -0.5, 0.1, 8.0)
    np.testing.assert_allclose(
        ang,
        [
            -math.pi,
            math.pi - 0.5,
            math.pi - 1,
            math.pi - 1.5,
            math.pi - 2,
            math.pi - 2.5,
            math.pi - 3,
        ],
    )
    np.testing.assert_array_equal(m, [1.0, np.nan, 0.0, np.inf, np.inf, np.nan, np.nan])


def test_rate_monitor():
    mon = RateMonitor(5.0, window=5)
    assert all(mon.tick(0.2 * k) is None for k in range(10))  # on time
    slow = RateMonitor(5.0, window=5)
    warnings = [slow.tick(0.25 * k) for k in range(5)]  # 4 Hz: 20 % off
    assert warnings[:4] == [None] * 4 and "4.0 Hz" in warnings[4] and "5.0 Hz" in warnings[4]
    assert RateMonitor(5.0, window=5).tick(0.0) is None
    jitter = RateMonitor(5.0, window=5)  # 4 % late on average: within 10 %
    assert all(jitter.tick(0.208 * k) is None for k in range(8))
    back = RateMonitor(5.0, window=3)
    for t in (10.0, 10.25, 10.5):
        back.tick(t)
    assert back.tick(0.0) is None  # a clock jump back (a bag replayed again) restarts


def test_progress_checker_fires_after_the_timeout_within_the_radius():
    still = ProgressChecker(radius=0.5, timeout=10.0)
    # standing still: 10 s is not over the allowance, 10.2 s is
    assert [bool(still.check(t, (1.0, 2.0))) for t in (0.0, 5.0, 10.0, 10.2)] == [
        False,
        False,
        False,
        True,
    ]
    # dithering 0.4 m back and forth never leaves the 0.5 m disc: it fires too
    dither = ProgressChecker(0.5, 10.0)
    fired = [bool(dither.check(0.2 * k, (0.4 * (k % 2), 0.0))) for k in range(52)]
    assert fired.index(True) == 51  # 10.2 s after the first check
    # creeping at 0.06 m/s leaves the disc every 8.4 s: each exit starts a new window
    creep = ProgressChecker(0.5, 10.0)
    assert not any(creep.check(0.2 * k, (0.012 * k, 0.0)) for k in range(300))
    # not running (at the goal) restarts the window; so does a clock jump back
    paused = ProgressChecker(0.5, 10.0)
    paused.check(0.0, (0.0, 0.0))
    assert not paused.check(8.0, (0.0, 0.0), running=False)
    assert not paused.check(16.0, (0.0, 0.0)) and paused.check(18.2, (0.0, 0.0))
    assert not paused.check(1.0, (0.0, 0.0))  # a bag replayed again
    paused.reset()
    assert not paused.check(30.0, (0.0, 0.0))
    # a batch of robots at once (what the evaluation metric runs)
    batch = ProgressChecker(0.5, 10.0)
    batch.check(0.0, np.zeros((2, 3, 2)))
    moved = np.zeros((2, 3, 2))
    moved[1, 2] = (0.6, 0.0)
    np.testing.assert_array_equal(
        batch.check(10.5, moved, running=[True, True, False]), [[1, 1, 0], [1, 1, 0]]
    )
    assert "0.5 m in 10 s, 1.25 m from the goal" in batch.message(1.25)
    with pytest.raises(ValueError, match="radius: must be > 0 m"):
        ProgressChecker(radius=0.0)


def test_resolve_policy(tmp_path, tiny_policy):
    assert resolve_policy(str(tiny_policy)) == tiny_policy
    assert resolve_policy(str(tiny_policy.parent)) == tiny_policy  # an export folder
    with pytest.raises(PolicyFileError, match=r"'turtlebot3_lds'.*shipped: .*policy\.npz"):
        resolve_policy("turtlebot3_lds")


def test_limit_acceleration_matches_the_simulator():
    import jax.numpy as jnp

    from jaxnav.sim.dynamics import limit_acceleration as sim_limit

    # hand values: burger limits 2.5 m/s^2, 3.2 rad/s^2 at dt 0.2 -> 0.5 m/s, 0.64 rad/s
    assert limit_acceleration((0.22, -2.84), (0.0, 2.0), "diff", 0.2, 2.5, 3.2) == (
        pytest.approx(0.22),
        pytest.approx(1.36),
    )
    # holonomic: the change of (vx, vy) is clipped to norm 1.0 * 0.2 = 0.2 m/s
    vx, vy = limit_acceleration((1.0, 0.0), (0.0, 0.0), "holonomic", 0.2, 1.0, 0.0)
    assert (vx, vy) == (pytest.approx(0.2), 0.0)
    rng = np.random.default_rng(0)
    for kind in ("diff", "holonomic"):
        cmd, vel = rng.uniform(-2, 2, (2, 8, 2))
        want = np.asarray(sim_limit(jnp.asarray(vel), jnp.asarray(cmd), kind, 0.2, 1.5, 2.0))
        got = [limit_acceleration(c, v, kind, 0.2, 1.5, 2.0) for c, v in zip(cmd, vel)]
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)


def test_policy_runner_passes_old_exports_and_opt_out_through(tiny_policy):
    policy = load_policy(tiny_policy)
    scan, pose, goal = np.full(36, 3.0), (0.0, 0.0, 0.0), (2.0, 1.0)
    for meta_limits, opt in ((True, False), (False, True)):
        if not meta_limits:  # a policy.json from before the limits were recorded
            policy.meta["robot"] = {
                k: v for k, v in policy.meta["robot"].items() if not k.startswith("max_acc")
            }
        runner = PolicyRunner(policy, limit_acceleration=opt)
        assert runner.acc is None
        cmd = runner.step(scan[: len(runner.builder.beam_angles)], pose, (0.0, 0.0), goal)
        obs_v, obs_w = policy.command(
            ObservationBuilder(policy.meta).build(
                scan[: len(runner.builder.beam_angles)],
                runner.builder.goal_in_robot_frame(pose, goal),
                (0.0, 0.0),
            )
        )
        assert (cmd.v, cmd.w) == (pytest.approx(float(obs_v)), pytest.approx(float(obs_w)))


def test_yaw_of_quaternion():
    for yaw in (0.0, 0.3, -2.0, math.pi - 1e-6):
        assert yaw_of_quaternion(0, 0, math.sin(yaw / 2), math.cos(yaw / 2)) == pytest.approx(yaw)


def test_twist_conversions_by_kinematics():
    # an Odometry twist (linear.x, linear.y, angular.z) -> the policy's velocity pair
    assert velocity_from_twist("diff", 0.2, 0.05, -1.5) == (0.2, -1.5)
    assert velocity_from_twist("holonomic", 0.2, 0.05, -1.5) == (0.2, 0.05)
    # a command pair -> cmd_vel; a holonomic robot never turns
    assert twist_from_command("diff", 0.2, -1.5) == (0.2, 0.0, -1.5)
    assert twist_from_command("holonomic", 0.2, 0.05) == (0.2, 0.05, 0.0)
    for kind in ("diff", "holonomic"):
        assert velocity_from_twist(kind, *twist_from_command(kind, 0.3, 0.7)) == (0.3, 0.7)


def test_policy_runner_is_the_deploy_recipe(tiny_policy):
    policy = load_policy(tiny_policy)
    runner = PolicyRunner(policy, stop_distance=0.2, goal_tolerance=0.2)
    builder = ObservationBuilder(policy.meta)
    r = policy.meta["robot"]
    ranges = np.full(360, 2.0)
    ranges[180] = 0.15  # ahead, under the shield's 0.2 m
    for k, front in enumerate((2.0, 2.0, 0.15)):
        ranges[180] = front
        scan = runner.scan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5)
        pose, vel, goal = (0.1 * k, 0.0, 0.2), (0.1, 0.0), (2.0, 1.0)
        cmd = runner.step(scan, pose, vel, goal)
        obs = builder.build(
            builder.scan_from_laserscan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5),
            builder.goal_in_robot_frame(pose, goal),
            vel,
        )
        v, w = policy.command(obs)
        builder.record_action(policy.act(obs))
        # held to the trained acceleration limits from the measured velocity, then shielded
        acc = (r["max_acc_v"], r["max_acc_w"])
        v, w = limit_acceleration((float(v), float(w)), vel, "diff", runner.dt, *acc)
        want = shield(v, w, scan, builder.beam_angles, r["min_v"], r["max_v"][1], r["max_w"])
        assert (cmd.v, cmd.w, cmd.reason) == (want.v, want.w, want.reason)
    assert cmd.v == 0.0 and "forward stop" in cmd.reason
    at_goal = runner.step(scan, (2.0, 1.1, 0.0), (0.0, 0.0), (2.0, 1.0))
    assert at_goal.at_goal and (at_goal.v, at_goal.w) == (0.0, 0.0)


def test_policy_runner_holds_the_turn_rate_to_the_trained_limit(tiny_policy):
    # from a full turn either way the next command can change omega by max_acc_w * dt
    policy = load_policy(tiny_policy)
    r, beams = policy.meta["robot"], np.full(policy.meta["observation"]["num_beams"], 3.0)
    step = r["max_acc_w"] * float(policy.meta["action"]["dt"])
    assert step < r["max_w"]  # a bound that can bind
    changed = False
    for w0 in (-r["max_w"], r["max_w"]):
        limited = PolicyRunner(policy).step(beams, (0, 0, 0), (0.0, w0), (2.0, 1.0))
        free = PolicyRunner(policy, limit_acceleration=False).step(
            beams, (0, 0, 0), (0.0, w0), (2.0, 1.0)
        )
        assert abs(limited.w - w0) <= step + 1e-6
        changed |= abs(free.w - w0) > step + 1e-6 and limited.w != free.w
    assert changed


def test_policy_runner_can_limit_from_the_last_command(tiny_policy):
    # a base whose odometry lags reads standstill while the commands go out: limited from
    # the odometry every command stays one step from zero, limited from the last command
    # sent they ramp at the trained rate (the measured velocity again after reset)
    policy = load_policy(tiny_policy)
    beams = np.full(policy.meta["observation"]["num_beams"], 3.0)
    # a sluggish base (0.04 m/s and 0.1 rad/s per 0.2 s step), so the limit binds
    policy.meta["robot"] = {**policy.meta["robot"], "max_acc_v": 0.2, "max_acc_w": 0.5}
    dt, acc = float(policy.meta["action"]["dt"]), (0.2, 0.5)
    free = PolicyRunner(policy, limit_acceleration=False)
    odom, sent = PolicyRunner(policy), PolicyRunner(policy, limit_from="command")
    pose, still, goal = (0.0, 0.0, 0.0), (0.0, 0.0), (3.0, 0.5)
    prev = still
    for k in range(8):
        if k == 4:
            sent.reset(), free.reset(), odom.reset()
            prev = still
        want = free.step(beams, pose, still, goal)
        assert want.reason == ""  # an open scan: the shield leaves every command alone
        got_odom = odom.step(beams, pose, still, goal)
        got_sent = sent.step(beams, pose, still, goal)
        assert (got_odom.v, got_odom.w) == pytest.approx(
            limit_acceleration((want.v, want.w), still, "diff", dt, *acc)
        )
        assert (got_sent.v, got_sent.w) == pytest.approx(
            limit_acceleration((want.v, want.w), prev, "diff", dt, *acc)
        )
        prev = (got_sent.v, got_sent.w)
        # the open-loop ramp passes one step from the second tick on, and starts over at reset
        assert (got_sent.v > got_odom.v + 0.03) == (k % 4 > 0)
    with pytest.raises(ValueError, match=r"^limit_from: 'cmd' is not one of odometry, command"):
        PolicyRunner(policy, limit_from="cmd")


def test_tracks_turn_body_twists_and_drop_quiet_robots():
    from jaxnav.deploy import Tracks, track_from_odometry

    # heading +90 degrees: a body-forward 0.5 m/s is +y in the shared frame
    np.testing.assert_allclose(
        track_from_odometry(1.0, 2.0, math.pi / 2, 0.5, 0.1, 0.3),
        (1.0, 2.0, -0.1, 0.5, 0.3),
        atol=1e-12,
    )
    tracks = Tracks(timeout=0.5)
    tracks.update("/r3/odom", 10.0, (3.0, 0.0, 0.0, 0.0, 0.4))
    tracks.update("/r2/odom", 10.4, (2.0, 0.0, 0.0, 0.0, 0.3))
    np.testing.assert_array_equal(tracks.fresh(10.5)[:, 0], [2.0, 3.0])  # name order
    assert tracks.stale(10.5) == []
    np.testing.assert_array_equal(tracks.fresh(10.6)[:, 0], [2.0])  # /r3 quiet 0.6 s
    assert tracks.stale(10.6) == ["/r3/odom"]
    assert tracks.fresh(20.0).shape == (0, 5)
    with pytest.raises(ValueError, match="track_timeout: must be > 0 s"):
        Tracks(timeout=0.0)
