"""The open-space rule (jaxnav.deploy.open_space): hand-placed discs and lidar returns
that block or leave the way to the goal, checked against a brute-force sweep over time;
NumPy and jax.numpy agree; policy.json, the deploy Policy, the export and the eval CLIs
take it."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.deploy.open_space import (
    NO_HEADWAY,
    OpenSpaceSpec,
    detour_turns,
    open_space,
    parse_choice,
    pursue,
)
from tests.holonomic_obs import ANGLES, MAX_RANGE, SLICES, B, K, hand_obs, shipped_policy

SPEC = OpenSpaceSpec(horizon=2.0, margin=0.1)
NET = np.array([0.2, -0.5], np.float32)  # the network's proposal in every case
_obs = functools.partial(hand_obs, goal=(3.0, 0.0))


def _clear_by_sweep(obs, spec=SPEC) -> bool:
    """Whether full speed along the goal bearing stays clear of every disc and lidar
    return until the goal or the horizon, by stepping time finely (independent of the
    closed form)."""
    g, own = SLICES["goal"][0], SLICES["self"][0]
    dist, u = obs[g], obs[g + 1 : g + 3]
    radius, max_v = obs[own], obs[own + 1]
    vel = obs[slice(*SLICES["velocity"])] * max_v
    t = np.linspace(0.0, min(spec.horizon, dist / max_v), 4001)[:, None]
    me = u * max_v * t
    for k in range(K):
        x, y, rvx, rvy, r, flag = obs[SLICES["neighbors"][0] + 6 * k :][:6]
        if flag > 0.5:
            other = np.array([x, y]) + (np.array([rvx, rvy]) + vel) * t
            if np.min(np.linalg.norm(other - me, axis=-1)) < radius + r + spec.margin:
                return False
    ranges = obs[slice(*SLICES["lidar"])] * MAX_RANGE
    for a, rng in zip(ANGLES, ranges, strict=True):
        if rng < MAX_RANGE * (1 - 1e-4):
            p = rng * np.array([math.cos(a), math.sin(a)])
            if np.min(np.linalg.norm(p - me, axis=-1)) < radius + spec.margin:
                return False
    return True


CASES = {
    "open space": _obs(),
    "a wall return on the way": _obs(returns={4: 2.0}),
    "a wall return past the goal": _obs(goal=(1.5, 0.0), returns={4: 2.0}),
    "a wall return behind": _obs(returns={0: 0.5}),
    "a return beside the way, within the margin": _obs(returns={5: 0.55}),
    "a disc coming head on": _obs(discs=[(3.5, 0.0, -1.0, 0.0, 0.3)]),
    "a disc crossing later": _obs(discs=[(2.5, -4.0, 0.0, 1.0, 0.3)]),
    "a disc moving away ahead": _obs(discs=[(1.5, 0.0, 1.2, 0.0, 0.3)]),
    "a disc passing wide": _obs(discs=[(2.0, 2.0, -1.0, 0.0, 0.3)]),
    "a return on a moving disc": _obs(returns={4: 1.2}, discs=[(1.5, 0.0, 1.2, 0.0, 0.3)]),
}
EXPECTED = {
    "open space": True,
    "a wall return on the way": False,
    "a wall return past the goal": True,
    "a wall return behind": True,
    "a return beside the way, within the margin": False,
    "a disc coming head on": False,
    "a disc crossing later": True,
    "a disc moving away ahead": True,
    "a disc passing wide": True,
    "a return on a moving disc": True,
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_way_is_clear_exactly_when_a_sweep_says_so(case):
    obs = CASES[case]
    if case != "a return on a moving disc":  # that return belongs to the moving disc
        assert _clear_by_sweep(obs) == EXPECTED[case]
    out, clear = open_space(obs[None], NET[None], SLICES, ANGLES, MAX_RANGE, SPEC)
    assert bool(clear[0]) == EXPECTED[case]
    g = SLICES["goal"][0]
    want = obs[g + 1 : g + 3] if EXPECTED[case] else NET  # unit goal bearing = full speed
    np.testing.assert_allclose(out[0], want, atol=1e-6)


def test_a_longer_horizon_sees_the_crossing_disc():
    """A disc crossing 4 m ahead from 4 m to the side meets the robot at about 3.5 s:
    clear for 2 s, blocked for 5 s when the goal is far enough."""
    obs = _obs(goal=(6.0, 0.0), discs=[(4.0, -4.0, 0.0, 1.0, 0.3)])
    longer = OpenSpaceSpec(horizon=5.0)
    assert _clear_by_sweep(obs) and not _clear_by_sweep(obs, longer)
    for spec, clear in ((SPEC, True), (longer, False)):
        assert (
            bool(open_space(obs[None], NET[None], SLICES, ANGLES, MAX_RANGE, spec)[1][0]) == clear
        )


def test_near_keeps_the_network_beside_a_neighbour_off_the_way():
    """A disc standing 1 m to the left (edges 0.4 m apart) is not on the way to a goal
    3 m ahead: the rule drives straight, unless ``near`` exceeds that gap."""
    obs = _obs(discs=[(0.0, 1.0, 0.0, 0.0, 0.3)])
    assert _clear_by_sweep(obs)
    for near, replaced in ((0.0, True), (0.39, True), (0.41, False), (2.0, False)):
        spec = OpenSpaceSpec(horizon=2.0, margin=0.1, near=near)
        out, got = open_space(obs[None], NET[None], SLICES, ANGLES, MAX_RANGE, spec)
        assert bool(got[0]) == replaced, near
        np.testing.assert_allclose(out[0], (1.0, 0.0) if replaced else NET, atol=1e-6)


def test_a_detour_goes_round_a_parked_disc_only_when_the_network_makes_no_headway():
    """A disc standing 1.5 m straight ahead blocks the way to a goal 5 m ahead. Turned
    30 degrees either way the way passes its centre 0.75 m off, inside the 0.3 + 0.3 +
    0.2 m it needs; 60 degrees passes 1.3 m off: clear, right (-60) first. A lidar
    return 1.2 m away at -45 degrees (0.31 m off the -60 heading) blocks that side, so
    +60 is taken."""
    obs = _obs(goal=(5.0, 0.0), discs=[(1.5, 0.0, 0.0, 0.0, 0.3)])
    spec = OpenSpaceSpec(horizon=2.0, margin=0.2, detour=90.0)
    assert detour_turns(90.0) == pytest.approx(
        [0.0] + [math.radians(d) for d in (-30, 30, -60, 60, -90, 90)]
    )
    stuck = np.array([[0.05, 0.0]], np.float32)  # under NO_HEADWAY toward the goal
    assert 0.05 < NO_HEADWAY
    out, replaced = open_space(obs[None], stuck, SLICES, ANGLES, MAX_RANGE, spec)
    assert replaced[0]
    np.testing.assert_allclose(out[0], (0.5, -math.sqrt(0.75)), atol=1e-6)  # -60 degrees
    walled = _obs(goal=(5.0, 0.0), discs=[(1.5, 0.0, 0.0, 0.0, 0.3)], returns={3: 1.2})
    out, replaced = open_space(walled[None], stuck, SLICES, ANGLES, MAX_RANGE, spec)
    assert replaced[0]
    np.testing.assert_allclose(out[0], (0.5, math.sqrt(0.75)), atol=1e-6)  # +60 degrees
    # the network heading for the goal at half speed keeps its command
    going = np.array([[0.5, 0.1]], np.float32)
    out, replaced = open_space(obs[None], going, SLICES, ANGLES, MAX_RANGE, spec)
    assert not replaced[0]
    np.testing.assert_array_equal(out[0], going[0])
    # without a detour the blocked way leaves the network's command
    out, replaced = open_space(obs[None], stuck, SLICES, ANGLES, MAX_RANGE, SPEC)
    assert not replaced[0]


def test_numpy_and_jax_agree():
    obs = np.stack(list(CASES.values()))
    net = np.tile(NET, (len(obs), 1))
    spec = OpenSpaceSpec(horizon=2.0, margin=0.1, detour=120.0, near=0.2)
    a_np, c_np = open_space(obs, net, SLICES, ANGLES, MAX_RANGE, spec)
    # jitted: eager jax.numpy spends seconds dispatching the rule's small ops one by one
    run = jax.jit(lambda o, n: open_space(o, n, SLICES, jnp.asarray(ANGLES), MAX_RANGE, spec, jnp))
    a_jx, c_jx = run(obs, net)
    np.testing.assert_array_equal(c_np, np.asarray(c_jx))
    np.testing.assert_allclose(a_np, np.asarray(a_jx), atol=1e-6)


def test_spec_and_choice_parsing():
    assert OpenSpaceSpec.from_dict({"horizon": 3, "margin": "0.2"}) == OpenSpaceSpec(3.0, 0.2)
    assert OpenSpaceSpec.from_dict(SPEC.to_dict()) == SPEC
    with pytest.raises(ValueError, match="open_space.ttc is not a key"):
        OpenSpaceSpec.from_dict({"ttc": 1.0})
    with pytest.raises(ValueError, match="open_space.horizon must be a number"):
        OpenSpaceSpec.from_dict({"horizon": "far"})
    with pytest.raises(ValueError, match="open_space.horizon must be > 0 s"):
        OpenSpaceSpec(horizon=0.0)
    with pytest.raises(ValueError, match="open_space.margin must be >= 0 m"):
        OpenSpaceSpec(margin=-0.1)
    assert parse_choice("off") is None and parse_choice("on") == OpenSpaceSpec()
    assert parse_choice("3:0.2:60") == OpenSpaceSpec(3.0, 0.2, 60.0)
    assert parse_choice("3:0.2:0:1") == OpenSpaceSpec(3.0, 0.2, 0.0, 1.0)
    with pytest.raises(ValueError, match="open_space.near must be >= 0 m"):
        OpenSpaceSpec(near=-1.0)
    with pytest.raises(ValueError, match=r"open_space.detour must be degrees in \[0, 180\]"):
        OpenSpaceSpec(detour=200.0)
    assert parse_choice("3") == OpenSpaceSpec(3.0) and parse_choice("3:0.2") == OpenSpaceSpec(
        3.0, 0.2
    )
    assert parse_choice("3:0.2:0:0:60") == OpenSpaceSpec(3.0, 0.2, 0.0, 0.0, 60.0)
    for bad in (0.0, 120.0):
        with pytest.raises(ValueError, match=r"open_space.rotate must be degrees in \(0, 90\]"):
            OpenSpaceSpec(rotate=bad)
    for bad in ("far", "1:2:3:4:5:6", ""):
        with pytest.raises(ValueError, match=r"expected off, on or HORIZON\[:MARGIN"):
            parse_choice(bad)


def _shipped(section):
    """The shipped multi-robot policy, its policy.json given ``open_space: section``."""
    return shipped_policy(lambda meta: meta.update(open_space=section))


def test_deploy_policy_drives_straight_where_the_way_is_clear():
    from jaxnav.deploy.policy import PolicyFileError
    from jaxnav.deploy.velocity_filter import filter_velocity

    pol = _shipped(SPEC.to_dict())
    assert pol.open_space == SPEC
    o = pol.meta["observation"]
    sl = o["slices"]
    obs = np.zeros((2, pol.obs_dim), np.float32)
    obs[:, slice(*sl["lidar"])] = 1.0
    g = sl["goal"][0]
    obs[:, g : g + 3] = (4.0, 0.6, 0.8)
    obs[:, slice(*sl["self"])] = (0.3, 1.0)
    # the second robot has a disc standing 1.5 m along its way
    obs[1, sl["neighbors"][0] : sl["neighbors"][0] + 6] = (0.9, 1.2, 0.0, 0.0, 0.3, 1.0)
    net = pol.network_action(obs)
    beams = o["num_beams"]
    angles = o["lidar_angle_min"] + o["lidar_angle_increment"] * np.arange(beams)
    filt, _ = filter_velocity(
        obs, net, sl, angles.astype(np.float32), o["lidar_max_range"], pol.velocity_filter
    )
    got = pol.act(obs)
    np.testing.assert_allclose(got[0], (0.6, 0.8), atol=1e-6)  # straight, full speed
    np.testing.assert_allclose(got[1], filt[1], atol=1e-6)  # the network, filtered
    np.testing.assert_allclose(pol.act(obs[0]), got[0], atol=1e-6)
    np.testing.assert_allclose(pol.command(obs[0]), (0.6, 0.8), atol=1e-6)  # m/s at 1 m/s
    for bad, match in (({"horizon": -1.0}, "open_space.horizon must be > 0"), (2.0, "mapping")):
        with pytest.raises(PolicyFileError, match=match):
            _shipped(bad)


# the diff-drive rule (pursue): a robot of radius 0.1 m, 0.2 m/s, 2 rad/s, 4 rad/s^2
DIFF = {"min_v": 0.0, "max_w": 2.0, "max_acc_w": 4.0}
DIFF_SPEC = OpenSpaceSpec(horizon=30.0, margin=0.1, rotate=30.0)


def _diff_obs(goal, points=()):
    """An observation of :data:`SLICES` for the diff-drive robot and beam angles (B,) with
    a lidar return at each of ``points`` [(x, y)] (m, robot frame), the rest at range."""
    angles = ANGLES.copy()
    ranges = {}
    for k, (x, y) in enumerate(points):
        angles[k] = math.atan2(y, x)
        ranges[k] = math.hypot(x, y)
    return hand_obs(goal=goal, radius=0.1, max_v=0.2, returns=ranges), angles


def _pursue(obs, angles, spec=DIFF_SPEC, xp=np):
    return pursue(obs[None], NET[None], SLICES, angles, MAX_RANGE, spec, *DIFF.values(), xp=xp)


def _arc_clear_by_stepping(obs, angles, spec=DIFF_SPEC) -> bool:
    """Whether the unicycle driven at the arc's constant (v, omega), from the heading the
    turn ends at, keeps ``spec.margin`` from every return until it reaches the goal, by
    stepping it finely (independent of the closed form)."""
    g = SLICES["goal"][0]
    d, bearing = obs[g], math.atan2(obs[g + 2], obs[g + 1])
    lim = math.radians(spec.rotate)
    b = max(-lim, min(lim, bearing))
    kappa = 2 * math.sin(b) / d
    pos, theta, step = np.zeros(2), bearing - b, 1e-3  # m of arc a step
    goal = d * np.array([math.cos(bearing), math.sin(bearing)])
    ranges = obs[slice(*SLICES["lidar"])] * MAX_RANGE
    pts = np.stack([ranges * np.cos(angles), ranges * np.sin(angles)], -1)[ranges < MAX_RANGE]
    for _ in range(int(4 * d / step)):
        if len(pts) and np.min(np.linalg.norm(pts - pos, axis=-1)) < 0.1 + spec.margin:
            return False
        if np.linalg.norm(goal - pos) < 2 * step:
            return True
        pos = pos + step * np.array([math.cos(theta), math.sin(theta)])
        theta += kappa * step
    raise AssertionError("the stepped arc missed the goal")


# goal 3 m ahead, 1 m left: an arc of radius 5 m (curvature 0.2) bulging 0.257 m right of
# the chord, through (1.581, 0.256) at its middle
ARC_CASES = {
    "open": ((3.0, 1.0), [], True),
    "a return on the chord's middle, off the arc": ((3.0, 1.0), [(1.5, 0.5)], True),
    "a return on the arc's middle": ((3.0, 1.0), [(1.581, 0.256)], False),
    "a return 0.15 m right of the arc": ((3.0, 1.0), [(1.59, 0.106)], False),
    "a return 0.25 m right of the arc": ((3.0, 1.0), [(1.596, 0.006)], True),
    "a return past the goal": ((3.0, 1.0), [(3.5, 1.2)], True),
    "a return by the goal": ((3.0, 1.0), [(3.1, 1.05)], False),
    "a goal behind, a wall ahead": ((-2.0, 0.5), [(1.0, 0.0)], True),
    # turned to 30 degrees off, the arc bulges 0.276 m from the chord to its right
    "a goal behind, a return on the chord": ((-2.0, 0.5), [(-1.0, 0.25)], True),
    "a goal behind, a return on the arc": ((-2.0, 0.5), [(-0.933, 0.518)], False),
}


@pytest.mark.parametrize("case", sorted(ARC_CASES))
def test_pursuit_arc_clear_exactly_when_stepping_it_says_so(case):
    goal, points, clear = ARC_CASES[case]
    obs, angles = _diff_obs(goal, points)
    assert _arc_clear_by_stepping(obs, angles) == clear
    out, replaced = _pursue(obs, angles)
    assert bool(replaced[0]) == clear
    if not clear:
        np.testing.assert_array_equal(out[0], NET)


def test_pursuit_commands_by_hand():
    """Ahead: full speed, no turn. 18.4 degrees left at 3.16 m: the arc's curvature 0.2,
    omega 0.04 rad/s (a1 0.02). Behind (180 degrees) in open space: top speed and the top
    turn rate (sqrt(2 * 4 * pi) > 2). 90 degrees left with a return 0.3 m to the right:
    the turn's loop (0.2 m/s for pi/4 + 1/2 s to turn pi/2: 0.257 m, plus 0.2 m) would
    reach it, so it turns in place, omega min(2, sqrt(2 * 4 * pi/2)) = 2."""
    cases = [
        ((2.0, 0.0), [], (1.0, 0.0)),
        ((3.0, 1.0), [], (1.0, 0.02)),
        ((-2.0, 1e-4), [], (1.0, 1.0)),
        ((0.0, 1.5), [(0.0, -0.3)], (-1.0, 1.0)),
        ((0.0, 1.5), [(0.0, -0.5)], (1.0, 1.0)),  # 0.5 m: beyond the loop's reach
    ]
    for goal, points, want in cases:
        obs, angles = _diff_obs(goal, points)
        out, replaced = _pursue(obs, angles)
        assert replaced[0], goal
        np.testing.assert_allclose(out[0], want, atol=1e-5, err_msg=str(goal))
    # 0.3 rad off at 2 m with rotate=10 degrees, the turn slows as it comes round:
    # omega sqrt(2 * 4 * 0.3) = 1.549 rad/s
    obs, angles = _diff_obs((2 * math.cos(0.3), 2 * math.sin(0.3)))
    out, _ = _pursue(obs, angles, OpenSpaceSpec(horizon=30.0, margin=0.1, rotate=10.0))
    np.testing.assert_allclose(out[0], (1.0, math.sqrt(8 * 0.3) / 2), atol=1e-5)
    # a short horizon checks only the first metres: the return on the arc's far end
    # stops blocking
    obs, angles = _diff_obs((3.0, 1.0), [(2.8, 0.85)])
    assert not _pursue(obs, angles)[1][0]
    assert _pursue(obs, angles, OpenSpaceSpec(horizon=5.0, margin=0.1))[1][0]


def test_pursuit_reads_a_diff_drive_velocity_slot_and_moving_discs():
    """A diff drive's velocity slot is (v / max_v, omega / max_w): a disc standing
    0.45 m right of the way (edges 0.15 m apart, over the 0.1 m margin) leaves it clear
    whatever the robot's turn rate; the same disc walking into the way at 0.1 m/s
    meets the robot (which reaches it after 5 s at 0.2 m/s) and blocks it."""
    for disc, clear in (((1.0, -0.45, 0.0, 0.0, 0.2), True), ((1.0, -0.5, 0.0, 0.1, 0.2), False)):
        for omega in (0.0, 1.0, -1.0):
            obs = hand_obs(goal=(2.0, 0.0), radius=0.1, max_v=0.2, vel=(0.2, 0.0), discs=[disc])
            obs[SLICES["velocity"][0] + 1] = omega  # turning at the top rate
            _, replaced = _pursue(obs, ANGLES)
            assert bool(replaced[0]) == clear, (disc, omega)


def test_pursuit_numpy_and_jax_agree():
    """One batch: row k holds case k's return on beam k (the beams' angles shared)."""
    cases = [c for c in ARC_CASES.values() if len(c[1]) == 1][:B]
    angles = ANGLES.copy()
    rows = []
    for k, (goal, ((x, y),), _) in enumerate(cases):
        angles[k] = math.atan2(y, x)
        rows.append(hand_obs(goal=goal, radius=0.1, max_v=0.2, returns={k: math.hypot(x, y)}))
    obs = np.stack(rows)
    net = np.tile(NET, (len(obs), 1))
    a_np, r_np = pursue(obs, net, SLICES, angles, MAX_RANGE, DIFF_SPEC, *DIFF.values())
    run = jax.jit(
        lambda o, n, a: pursue(o, n, SLICES, a, MAX_RANGE, DIFF_SPEC, *DIFF.values(), jnp)
    )
    a_jx, r_jx = run(obs, net, angles)
    assert r_np.tolist() == [c[2] for c in cases] == np.asarray(r_jx).tolist()
    np.testing.assert_allclose(a_np, np.asarray(a_jx), atol=1e-5)


def test_a_diff_drive_policy_takes_the_pursuit_rule(tiny_policy, tmp_path):
    import json
    import shutil

    from jaxnav.deploy import load_policy
    from jaxnav.deploy.policy import PolicyFileError

    path = tmp_path / "policy.npz"
    shutil.copy(tiny_policy, path)
    meta = json.loads(tiny_policy.with_suffix(".json").read_text())
    for section, match in (({"detour": 30}, "detour must be 0"), ([], "mapping")):
        meta["open_space"] = section
        path.with_suffix(".json").write_text(json.dumps(meta))
        with pytest.raises(PolicyFileError, match=match):
            load_policy(path)
    meta["open_space"] = {"horizon": 10.0}
    path.with_suffix(".json").write_text(json.dumps(meta))
    pol = load_policy(path)
    sl = pol.meta["observation"]["slices"]
    obs = np.zeros(pol.obs_dim, np.float32)
    obs[slice(*sl["lidar"])] = 1.0  # open scan
    g = sl["goal"][0]
    obs[g : g + 3] = (2.0, 1.0, 0.0)  # 2 m straight ahead
    obs[slice(*sl["self"])] = (0.105, 0.22)
    np.testing.assert_allclose(pol.act(obs), (1.0, 0.0), atol=1e-6)
    np.testing.assert_allclose(pol.command(obs), (0.22, 0.0), atol=1e-6)  # m/s, rad/s
    obs[slice(*sl["lidar"])] = 0.2  # walled in: the network's own action
    np.testing.assert_allclose(pol.act(obs), pol.network_action(obs), atol=1e-6)


def test_eval_cli_open_space_choices():
    from jaxnav.config import ConfigError
    from jaxnav.eval.cli import with_open_space
    from jaxnav.eval.controller import load_controller

    orca = load_controller(baseline="orca")
    assert with_open_space(orca, "on") is orca  # baselines plan their own way
    shipped = load_controller(policy="multirobot-anyn")
    assert with_open_space(shipped, "policy") is shipped
    on = with_open_space(shipped, "3:0.2")
    assert on.open_space == OpenSpaceSpec(3.0, 0.2) and on.name.endswith("+open3:0.2")
    assert with_open_space(on, "off").open_space is None
    with pytest.raises(ConfigError, match="expected off, on or HORIZON"):
        with_open_space(shipped, "wide")
