"""The open-space rule (jaxnav.deploy.open_space): hand-placed discs and lidar returns
that block or leave the way to the goal, checked against a brute-force sweep over time;
NumPy and jax.numpy agree; policy.json, the deploy Policy, the export and the eval CLIs
take it."""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.deploy.open_space import (
    NO_HEADWAY,
    OpenSpaceSpec,
    detour_turns,
    open_space,
    parse_choice,
)
from tests.holonomic_obs import ANGLES, MAX_RANGE, SLICES, K, hand_obs, shipped_policy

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
    a_jx, c_jx = open_space(
        jnp.asarray(obs), jnp.asarray(net), SLICES, jnp.asarray(ANGLES), MAX_RANGE, spec, jnp
    )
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
    for bad in ("far", "1:2:3:4:5", ""):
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


def test_a_diff_drive_policy_cannot_take_the_rule(tiny_policy, tmp_path):
    import json
    import shutil

    from jaxnav.deploy import load_policy
    from jaxnav.deploy.policy import PolicyFileError

    path = tmp_path / "policy.npz"
    shutil.copy(tiny_policy, path)
    meta = json.loads(tiny_policy.with_suffix(".json").read_text())
    meta["open_space"] = {}
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError, match="open_space needs a holonomic policy"):
        load_policy(path)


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
