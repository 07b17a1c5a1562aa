"""The velocity-obstacle safety filter (jaxnav.deploy.velocity_filter): hand-placed discs
and lidar returns, checked against a brute-force sweep over time; NumPy and jax.numpy
give the same picks; policy.json, the deploy Policy and the evaluation take it."""

from __future__ import annotations

import functools
import math

import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.deploy.velocity_filter import (
    NUM_CANDIDATES,
    FilterSpec,
    candidate_velocities,
    filter_velocity,
    time_to_contact,
)
from tests.holonomic_obs import ANGLES, MAX_RANGE, SLICES, K, hand_obs, shipped_policy

SPEC = FilterSpec()
_obs = functools.partial(hand_obs, vel=(1.0, 0.0))


def _safe_by_sweep(obs, c, spec=SPEC):
    """Whether velocity ``c`` (m/s) keeps clear of every disc for ``horizon`` s and every
    return for ``wall_horizon`` s, by stepping time finely (independent of the closed
    form, and without the rule that a return on a disc belongs to it)."""
    radius, max_v = obs[SLICES["self"][0]], obs[SLICES["self"][0] + 1]
    vel = obs[slice(*SLICES["velocity"])] * max_v
    for k in range(K):
        x, y, rvx, rvy, r, flag = obs[SLICES["neighbors"][0] + 6 * k :][:6]
        if flag < 0.5:
            continue
        t = np.linspace(0.0, spec.horizon, 4001)[:, None]
        rel = np.array([x, y]) + (np.array([rvx, rvy]) + vel - c) * t
        if np.min(np.linalg.norm(rel, axis=-1)) < radius + r + spec.margin:
            return False
    return True


def test_time_to_contact_by_hand():
    ttc = lambda p, w, r: float(time_to_contact(np.array(p), np.array(w), np.array(r)))
    assert ttc([3.0, 0.0], [-1.0, 0.0], 1.0) == pytest.approx(2.0)  # head on
    assert ttc([3.0, 2.0], [-1.0, 0.0], 1.0) == math.inf  # passes 2 m off
    assert ttc([3.0, 0.5], [-2.0, 0.0], 1.0) == pytest.approx((3.0 - math.sqrt(0.75)) / 2.0)
    assert ttc([3.0, 0.0], [1.0, 0.0], 1.0) == math.inf  # moving away
    assert ttc([0.5, 0.0], [-1.0, 0.0], 1.0) == 0.0  # within and closing in
    assert ttc([0.5, 0.0], [1.0, 0.0], 1.0) == math.inf  # within, backing out


def test_candidates_start_with_the_proposal_and_end_standing():
    u = np.array([[0.3, 0.4], [0.0, 0.0]], np.float32)
    c = candidate_velocities(u, np.array([1.0, 1.0], np.float32))
    assert c.shape == (2, NUM_CANDIDATES, 2)
    np.testing.assert_array_equal(c[:, 0], u)
    np.testing.assert_array_equal(c[:, -1], 0.0)
    speeds = np.linalg.norm(c[:, 1:-1], axis=-1)
    # max(|u|, max_v / 2) = 0.5 m/s times 1, 0.6, 0.3
    np.testing.assert_allclose(np.unique(speeds.round(5)), [0.15, 0.3, 0.5], atol=1e-5)


def _filter(obs, action):
    """One robot's filtered action and whether it changed (NumPy)."""
    out, changed = filter_velocity(
        obs[None], np.asarray(action, np.float32)[None], SLICES, ANGLES, MAX_RANGE, SPEC
    )
    return out[0], bool(changed[0])


def test_a_safe_proposal_passes_unchanged():
    # a disc 3 m ahead coming at 0.5 m/s: contact in 2.35 / 1.5 s > 1 s
    obs = _obs(discs=[(3.0, 0.0, -0.5, 0.0, 0.3)], returns={4: 3.0 - 0.3})
    a = np.array([1.0, 0.0], np.float32)
    out, changed = _filter(obs, a)
    assert not changed
    np.testing.assert_array_equal(out, a)


def test_a_disc_ahead_is_avoided_by_the_nearest_safe_candidate():
    # a standing disc 1.5 m ahead: at 1 m/s the robot touches it (plus margin) in 0.85 s
    obs = _obs(discs=[(1.5, 0.0, 0.0, 0.0, 0.3)])
    a = np.array([1.0, 0.0], np.float32)
    assert not _safe_by_sweep(obs, a)
    out, changed = _filter(obs, a)
    assert changed
    assert _safe_by_sweep(obs, out * 1.0)
    # no safe candidate lies nearer the proposal
    cands = candidate_velocities(a[None], np.array([1.0], np.float32))[0]
    nearer = [c for c in cands if np.sum((c - a) ** 2) < np.sum((out - a) ** 2) - 1e-6]
    assert nearer and not any(_safe_by_sweep(obs, c) for c in nearer)


def test_a_wall_ahead_slows_or_turns_the_robot():
    # a return 0.6 m straight ahead: touched (radius 0.3 + 0.02 m) in 0.28 s < 0.5 s
    obs = _obs(returns={4: 0.6})
    out, changed = _filter(obs, np.array([1.0, 0.0], np.float32))
    assert changed
    ahead = np.array([0.6, 0.0])
    t = np.linspace(0.0, SPEC.wall_horizon, 2001)[:, None]
    assert np.min(np.linalg.norm(ahead - out * t, axis=-1)) >= 0.3 + SPEC.wall_margin - 1e-4


def test_a_return_on_a_neighbour_moves_with_it():
    # the neighbour 0.9 m ahead drives away at 1.5 m/s; the lidar return 0.6 m ahead is
    # its near edge: not a wall
    disc = (0.9, 0.0, 1.5, 0.0, 0.3)
    obs = _obs(discs=[disc], returns={4: 0.6})
    _, changed = _filter(obs, np.array([1.0, 0.0], np.float32))
    assert not changed
    # without its slot, the same return is a static point in the way
    alone = _obs(returns={4: 0.6})
    assert _filter(alone, np.array([1.0, 0.0], np.float32))[1]


def test_nothing_safe_backs_out_of_a_contact():
    # a disc already within reach and closing in: every forward candidate touches at 0;
    # the pick moves away from it
    obs = _obs(vel=(0.0, 0.0), discs=[(0.55, 0.0, -1.0, 0.0, 0.3)])
    out, changed = _filter(obs, np.array([1.0, 0.0], np.float32))
    assert changed and out[0] < 0


def test_numpy_and_jax_pick_the_same():
    cases = [
        (_obs(discs=[(1.5, 0.0, 0.0, 0.0, 0.3)]), (1.0, 0.0)),
        (_obs(returns={4: 0.6, 5: 0.8}), (0.8, 0.3)),
        (_obs(discs=[(0.9, 0.0, 1.5, 0.0, 0.3), (1.2, 1.0, -0.2, -1.0, 0.5)]), (0.5, 0.5)),
        (_obs(vel=(0.0, 0.0), discs=[(0.55, 0.0, -1.0, 0.0, 0.3)]), (1.0, 0.0)),
        (_obs(), (0.0, 0.0)),
    ]
    obs = np.stack([o for o, _ in cases])
    act = np.asarray([a for _, a in cases], np.float32)
    a_np, c_np = filter_velocity(obs, act, SLICES, ANGLES, MAX_RANGE, SPEC)
    a_jx, c_jx = filter_velocity(
        jnp.asarray(obs), jnp.asarray(act), SLICES, jnp.asarray(ANGLES), MAX_RANGE, SPEC, jnp
    )
    np.testing.assert_allclose(np.asarray(a_jx), a_np, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(c_jx), c_np)
    assert c_np.tolist() == [True, True, True, True, False]


def test_spec_rejects_bad_values():
    with pytest.raises(ValueError, match="velocity_filter.horizon must be > 0"):
        FilterSpec(horizon=0.0)
    with pytest.raises(ValueError, match="velocity_filter.margin must be >= 0"):
        FilterSpec(margin=-0.1)
    with pytest.raises(ValueError, match="velocity_filter.ttc is not a key"):
        FilterSpec.from_dict({"ttc": 1.0})


_shipped = shipped_policy


def test_deploy_policy_applies_its_filter():
    from jaxnav.deploy.policy import PolicyFileError

    def add(meta):
        meta["velocity_filter"] = {"horizon": 1.0, "margin": 0.05}

    def drop(meta):
        meta.pop("velocity_filter", None)

    with_f, without = _shipped(add), _shipped(drop)
    assert with_f.velocity_filter == FilterSpec(horizon=1.0, margin=0.05)
    # the policy's own observation layout, a standing disc right ahead of a fast robot
    sl = with_f.meta["observation"]["slices"]
    obs = np.zeros(with_f.obs_dim, np.float32)
    obs[slice(*sl["lidar"])] = 1.0
    obs[sl["goal"][0] : sl["goal"][0] + 3] = (5.0, 1.0, 0.0)
    obs[sl["velocity"][0]] = 1.0
    obs[sl["self"][0] : sl["self"][0] + 2] = (0.3, 1.0)
    obs[sl["neighbors"][0] : sl["neighbors"][0] + 6] = (1.0, 0.0, -1.0, 0.0, 0.3, 1.0)
    raw = with_f.raw_action(obs)
    np.testing.assert_array_equal(without.act(obs), raw)
    filtered = with_f.act(obs)
    assert not np.allclose(filtered, raw)
    np.testing.assert_allclose(with_f.act(obs[None])[0], filtered, atol=1e-6)
    # the filtered action in m/s, scaled by this robot's own top speed (1 m/s; the
    # policy's range tops out at 1.5)
    assert with_f.meta["robot"]["max_v"][1] == 1.5
    np.testing.assert_allclose(with_f.command(obs), filtered * 1.0, atol=1e-6)

    def bad(meta):
        meta["velocity_filter"] = {"horizon": -1.0}

    with pytest.raises(PolicyFileError, match="velocity_filter.horizon must be > 0"):
        _shipped(bad)

    def diff(meta):
        meta["velocity_filter"] = {}
        meta["action"]["kinematics"] = "diff"

    with pytest.raises(PolicyFileError, match="needs a holonomic policy"):
        _shipped(diff)


def test_eval_cli_velocity_filter_choices():
    from jaxnav.config import ConfigError
    from jaxnav.eval.cli import with_filter
    from jaxnav.eval.controller import load_controller

    orca = load_controller(baseline="orca")
    assert with_filter(orca, "policy") is orca
    on = with_filter(orca, "on")
    assert on.velocity_filter == FilterSpec() and on.name == "orca+filter"
    assert with_filter(on, "off").velocity_filter is None
    tuned = with_filter(orca, "0.75:0.05:0.5")
    assert tuned.velocity_filter == FilterSpec(horizon=0.75, wall_horizon=0.5)
    assert tuned.name == "orca+filter0.75:0.05:0.5"
    assert with_filter(orca, "1:0.1:0.4:r").velocity_filter.reciprocal
    for bad in ("yes", "1:0.1", "1:0.1:0.4:x", "a:b:c", "-1:0.1:0.5"):
        with pytest.raises(ConfigError, match="velocity_filter"):
            with_filter(orca, bad)


def test_export_writes_the_deploy_sections_for_a_holonomic_policy(tmp_path):
    import jax

    import jaxnav
    from jaxnav.algorithms import make_algorithm
    from jaxnav.deploy import load_policy
    from jaxnav.deploy.open_space import OpenSpaceSpec
    from jaxnav.deploy.policy import PolicyFileError
    from jaxnav.export import deploy_sections, export_policy

    def export(dynamics):
        cfg = jaxnav.load_config(
            None, [f"env.dynamics={dynamics}", "env.lidar.num_beams=8", "network.hidden=[8]"]
        )
        env, params = jaxnav.make_env(cfg.env)
        algo = make_algorithm(cfg, env, params)
        actor, stats = algo.policy_params(jax.jit(algo.init)(jax.random.PRNGKey(0)))
        deploy = deploy_sections(SPEC, 30.0, OpenSpaceSpec(3.0, 0.2))
        return export_policy(
            tmp_path / dynamics, actor, stats, True, algo.policy_kind, cfg, env, cfg.algo, deploy
        )

    pol = load_policy(export("holonomic"))
    assert pol.velocity_filter == SPEC and pol.goal_frame == pytest.approx(math.radians(30))
    assert pol.open_space == OpenSpaceSpec(3.0, 0.2)
    with pytest.raises(PolicyFileError, match="needs a holonomic policy"):
        export("turtlebot3_burger")


def test_the_reciprocal_check_takes_half_of_the_avoidance():
    """A robot at 1 m/s slowing to 0.9 m/s, a standing disc 1.5 m ahead (edges 0.85 m
    apart): at 0.9 m/s contact comes in 0.944 s, inside the 1 s horizon, so the plain
    check changes the proposal. The reciprocal one judges 2 x 0.9 - 1 = 0.8 m/s, contact
    in 1.0625 s: it passes."""
    obs = _obs(discs=[(1.5, 0.0, 0.0, 0.0, 0.3)])
    a = np.asarray([0.9, 0.0], np.float32)
    assert _filter(obs, a)[1]
    mutual = FilterSpec(reciprocal=True)
    out, changed = filter_velocity(obs[None], a[None], SLICES, ANGLES, MAX_RANGE, mutual)
    assert not changed[0]
    np.testing.assert_array_equal(out[0], a)
    assert FilterSpec.from_dict({"reciprocal": True}) == mutual
    with pytest.raises(ValueError, match="reciprocal must be true or false"):
        FilterSpec.from_dict({"reciprocal": 1.0})
