"""The predictive dodge (jaxnav.deploy.dodge): its settings, hand-made scenes in NumPy,
and the same numbers from jax.numpy."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.deploy.dodge import DodgeSpec, dodge, parse_choice
from jaxnav.deploy.velocity_filter import POINT_IN_DISC, off_discs

RADIUS, MAX_V, MAX_W = 0.105, 0.22, 2.84  # TurtleBot3 burger
LIMITS = (0.0, MAX_W, 2.5, 3.2, 0.2)  # min_v, max_w, acc_v, acc_w, dt
AHEAD = np.array([[MAX_V, 0.0]], np.float32)  # full speed straight on, from rest
SPEC = DodgeSpec()


def _run(discs=(), points=(), goal=(3.0, 0.0), proposal=AHEAD, xp=np, spec=SPEC, vel=(0, 0)):
    """One robot at the origin heading +x, at the command ``vel`` (rest by default).
    discs: rows x, y, vx, vy, r; points: lidar returns (x, y)."""
    d = np.zeros((1, max(len(discs), 1), 5), np.float32)
    d[0, : len(discs)] = np.reshape(discs, (-1, 5))
    dv = np.arange(d.shape[1])[None] < len(discs)
    p = np.zeros((1, max(len(points), 1), 2), np.float32)
    p[0, : len(points)] = np.reshape(points, (-1, 2))
    pv = np.arange(p.shape[1])[None] < len(points)
    args = (
        proposal,
        np.asarray([vel], np.float32),
        np.asarray([goal], np.float32),
        p,
        pv,
        d,
        dv,
        np.array([RADIUS], np.float32),
        np.array([MAX_V], np.float32),
    )
    cmd, replaced = dodge(*(xp.asarray(a) for a in args), LIMITS, 0.1, spec, xp)
    return np.asarray(cmd)[0], bool(np.asarray(replaced)[0])


def test_settings():
    assert parse_choice("off") is None and parse_choice("on") == DodgeSpec()
    assert parse_choice("2:0.6") == DodgeSpec(horizon=2.0, switch=0.6)
    assert parse_choice("on,vel_error=0.1,steady=0.5") == DodgeSpec(vel_error=0.1, steady=0.5)
    assert parse_choice("2,pos_error=0.05") == DodgeSpec(horizon=2.0, pos_error=0.05)
    for bad in ("fast", "1:2:3", "", "on,vel_error", "off,steady=1"):
        with pytest.raises(ValueError, match="HORIZON"):
            parse_choice(bad)
    with pytest.raises(ValueError, match="dodge.steady must be a number, got 'x'"):
        parse_choice("on,steady=x")
    with pytest.raises(ValueError, match="switch must be < horizon"):
        parse_choice("1:1")
    with pytest.raises(ValueError, match="dodge.margin must be >= 0"):
        DodgeSpec(margin=-0.1)
    with pytest.raises(ValueError, match="dodge.vel_error must be >= 0"):
        DodgeSpec.from_dict({"vel_error": "-0.1"})
    with pytest.raises(ValueError, match="dodge.speed is not a key"):
        DodgeSpec.from_dict({"speed": 1.0})
    assert DodgeSpec.from_dict({"horizon": 2}).horizon == 2.0


def test_open_space_keeps_the_proposal():
    cmd, replaced = _run()
    assert not replaced and np.array_equal(cmd, AHEAD[0])


def test_a_disc_head_on_replaces_it():
    # 1.5 m ahead closing at 1.02 m/s: the held proposal touches it after 1.1 s
    cmd, replaced = _run(discs=[(1.5, 0.0, -0.8, 0.0, 0.25)])
    assert replaced and not np.array_equal(cmd, AHEAD[0])
    # the same disc crossing far behind the robot is no threat
    assert not _run(discs=[(-1.5, 1.0, 0.0, -0.8, 0.25)])[1]


def test_the_tracker_errors_grow_the_discs():
    """A still disc whose edge the straight path misses by 5 cm: kept as it is; replaced
    once the disc is grown by 10 cm of position error, or by 0.1 m/s of velocity error
    (0.1 m after 1 s, before the robot is beside it at 1.8 s)."""
    gap = 0.05
    disc = [(0.4, RADIUS + 0.25 + gap, 0.0, 0.0, 0.25)]
    assert not _run(discs=disc)[1]
    cmd, replaced = _run(discs=disc, spec=DodgeSpec(pos_error=2 * gap))
    assert replaced and cmd[1] < 0.0  # away from the disc, on the left
    assert _run(discs=disc, spec=DodgeSpec(vel_error=2 * gap))[1]
    assert not _run(discs=disc, spec=DodgeSpec(pos_error=0.5 * gap))[1]


def test_steady_keeps_the_turn_it_is_in():
    """A disc head-on, dead centre: left and right are equally good, so ``steady`` picks
    the side the robot already turns to."""
    disc = [(1.5, 0.0, -0.8, 0.0, 0.25)]
    for turn in (1.0, -1.0):
        cmd, replaced = _run(discs=disc, spec=DodgeSpec(steady=0.5), vel=(MAX_V, turn))
        assert replaced and np.sign(cmd[1]) == turn
    with pytest.raises(ValueError, match="dodge.steady must be >= 0"):
        DodgeSpec(steady=-1.0)


def test_returns_alone_never_replace_it():
    # a wall 0.2 m ahead is the policy's business: the dodge acts on tracked discs only
    wall = [(0.2, y) for y in np.linspace(-0.3, 0.3, 7)]
    cmd, replaced = _run(points=wall)
    assert not replaced and np.array_equal(cmd, AHEAD[0])


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["wall-left", "wall-right"])
def test_the_replacement_keeps_out_of_returns(side):
    """A disc head-on, a wall 0.25 m to one side: the dodge turns the other way (or
    waits), never into the wall."""
    wall = [(x, side * 0.25) for x in np.linspace(-0.3, 1.2, 16)]
    cmd, replaced = _run(discs=[(1.5, 0.0, -0.8, 0.0, 0.25)], points=wall)
    assert replaced and (cmd[0] == 0.0 or side * cmd[1] <= 0.0)


def test_returns_on_a_tracked_disc_are_that_disc():
    disc = np.array([[[0.4, 0.0, 1.0, 0.0, 0.25]]], np.float32)
    edge = 0.4 - 0.25  # the disc's near edge on the x axis
    pts = np.array(
        [
            [
                [edge, 0.0],
                [edge - POINT_IN_DISC + 0.01, 0.0],
                [edge - POINT_IN_DISC - 0.01, 0.0],
                [0.4, 1.0],
            ]
        ]
    )
    valid = np.array([[True, True, True, False]])
    got = off_discs(pts, valid, disc[..., :2], disc[..., 4], np.array([[True]]))
    np.testing.assert_array_equal(got, [[False, False, True, False]])
    untracked = off_discs(pts, valid, disc[..., :2], disc[..., 4], np.array([[False]]))
    np.testing.assert_array_equal(untracked, valid)


def test_arriving_first_keeps_it():
    # the goal 0.3 m ahead is reached in 1.4 s; the disc would arrive after 2.5 s
    disc = [(2.8, 0.0, -1.0, 0.0, 0.25)]
    assert not _run(discs=disc, goal=(0.3, 0.0))[1]
    assert _run(discs=disc)[1]


def test_overlap_weight_backs_out_of_a_disc_it_already_touches():
    """A still disc overlapping the robot by 5.5 cm: every sequence touches it at step 1,
    so without ``overlap_weight`` the costs tie and the proposal (driving in) wins; with
    it (the default) the dodge stops instead of going deeper."""
    disc = [(0.3, 0.0, 0.0, 0.0, 0.25)]
    cmd, replaced = _run(discs=disc, spec=DodgeSpec(overlap_weight=0.0))
    assert replaced and np.array_equal(cmd, AHEAD[0])
    cmd, replaced = _run(discs=disc)
    assert replaced and cmd[0] == 0.0


def test_jax_matches_numpy():
    rng = np.random.default_rng(0)
    n, b, k = 6, 12, 3
    args = (
        rng.uniform([0.0, -MAX_W], [MAX_V, MAX_W], (n, 2)).astype(np.float32),
        rng.uniform([0.0, -1.0], [MAX_V, 1.0], (n, 2)).astype(np.float32),
        rng.uniform(-2, 2, (n, 2)).astype(np.float32),
        rng.uniform(-1.5, 1.5, (n, b, 2)).astype(np.float32),
        rng.random((n, b)) < 0.7,
        np.concatenate(
            [rng.uniform(-2, 2, (n, k, 2)), rng.uniform(-1, 1, (n, k, 2)), np.full((n, k, 1), 0.2)],
            -1,
        ).astype(np.float32),
        rng.random((n, k)) < 0.8,
        np.full(n, RADIUS, np.float32),
        np.full(n, MAX_V, np.float32),
    )
    spec = DodgeSpec(pos_error=0.05, vel_error=0.05, steady=0.3, overlap_weight=1.0)  # all on
    want = dodge(*args, LIMITS, 0.1, spec, np)
    fn = jax.jit(lambda *a: dodge(*a, LIMITS, 0.1, spec, jnp))
    got = fn(*(jnp.asarray(a) for a in args))
    assert want[1].any() and not want[1].all()  # both outcomes occur
    np.testing.assert_array_equal(np.asarray(got[1]), want[1])
    np.testing.assert_allclose(np.asarray(got[0]), want[0], atol=1e-5)


def test_the_runner_dodges_tracked_discs_only():
    """PolicyRunner(dodge=...) on the shipped generalist: no tracks, the policy's own
    command; a disc coming head-on (odometry frame, the robot at (1, 1) facing +y),
    another command, marked in the reason."""
    from jaxnav.deploy import PolicyRunner, load_policy

    policy = load_policy("turtlebot3-generalist")
    beams = np.full(policy.meta["observation"]["num_beams"], 3.5, np.float32)
    pose, vel, goal = (1.0, 1.0, np.pi / 2), (0.2, 0.0), (1.0, 4.0)
    plain = PolicyRunner(policy, route=None).step(beams, pose, vel, goal)
    runner = PolicyRunner(policy, route=None, dodge=SPEC)
    assert runner.step(beams, pose, vel, goal) == plain
    runner.reset()
    far = np.array([[5.0, -3.0, 0.0, -0.5, 0.25]])  # walking away, far behind
    assert runner.step(beams, pose, vel, goal, others=far) == plain
    runner.reset()
    head_on = np.array([[1.0, 2.5, 0.0, -0.8, 0.25]])
    cmd = runner.step(beams, pose, vel, goal, others=head_on)
    assert cmd.reason.startswith("dodge") and (cmd.v, cmd.w) != (plain.v, plain.w)
    with pytest.raises(ValueError, match="dodge"):
        PolicyRunner(load_policy("multirobot-anyn"), dodge=SPEC)
