"""The success ceiling (jaxnav.eval.feasibility): hand-computed worlds in NumPy, and the
simulator's own robots never leaving the reachable sets."""

from __future__ import annotations

import numpy as np
import pytest

from jaxnav.eval.feasibility import reachable_arrival

V, DT, TOL, R = 0.22, 0.2, 0.2, 0.105  # a burger: m/s, s, m, m


def _world(segments=()) -> dict:
    segs = np.asarray(segments, np.float32).reshape(-1, 4)
    return {
        "segments": segs,
        "segment_mask": np.ones(len(segs), bool),
        "circles": np.zeros((0, 3), np.float32),
        "circle_mask": np.zeros(0, bool),
        "bounds": np.array([0.0, 0.0, 4.0, 4.0], np.float32),
    }


def _peds(track: np.ndarray, radius: float = 0.3):
    """(T+1, M, 2) track -> the (ped_pos, ped_radius, ped_mask) arguments."""
    m = track.shape[1]
    return track, np.full(m, radius), np.ones(m, bool)


def _arrive(world, start, goal, track, radius=0.3, **kw):
    return reachable_arrival(
        world, np.asarray(start), np.asarray(goal), R, V, DT, TOL, *_peds(track, radius), **kw
    )


def _far_away(steps: int) -> np.ndarray:
    """One pedestrian parked in a corner no trip here comes near."""
    return np.tile([[[3.7, 0.3]]], (steps + 1, 1, 1))


def test_open_room_arrival_is_a_tight_lower_bound():
    # 3 m to go, arriving within 0.2 m: a robot at 0.044 m per step needs 2.8 / 0.044 =
    # 63.6 -> step 64 (the simulator counts an arrival anywhere along the step)
    arrival, trapped = _arrive(_world(), (0.5, 3.5), (3.5, 3.5), _far_away(200))
    assert trapped == -1
    assert 0.9 * 64 <= arrival <= 64


def test_too_far_for_the_time_limit():
    arrival, trapped = _arrive(_world(), (0.5, 3.5), (3.5, 3.5), _far_away(50))
    assert (arrival, trapped) == (-1, -1)


def test_a_closed_wall_keeps_the_goal_out_of_reach():
    wall = [(2.0, 0.0, 2.0, 4.0)]
    arrival, trapped = _arrive(_world(wall), (1.0, 2.0), (3.0, 2.0), _far_away(300))
    assert (arrival, trapped) == (-1, -1)


def test_a_pedestrian_on_the_start_traps_every_way():
    track = np.tile([[[1.0, 1.0]]], (30, 1, 1))  # parked where the robot stands
    arrival, trapped = _arrive(_world(), (1.0, 1.0), (3.0, 3.0), track)
    assert (arrival, trapped) == (-1, 1)


def test_a_pedestrian_in_the_only_door_delays_the_arrival_until_it_leaves():
    # a wall down x = 2 with a 0.4 m door at y = 1.8..2.2; a pedestrian (r 0.3) stands in
    # the door for steps 0..99, then is gone (to a far corner). Waiting at (1.59, 2) and
    # going through the door's middle to the goal is 0.41 + 2.12 - 0.2 m = 53 steps.
    walls = [(2.0, 0.0, 2.0, 1.8), (2.0, 2.2, 2.0, 4.0)]
    track = np.tile([[[2.0, 2.0]]], (300, 1, 1))
    track[100:] = [3.7, 0.3]
    arrival, trapped = _arrive(_world(walls), (1.0, 2.0), (3.5, 3.5), track)
    assert trapped == -1
    assert 100 < arrival <= 100 + 54
    # with the door open from the start: past its upper jamb (less the radius, (2, 2.095))
    # it is 1.00 + 2.06 - 0.2 m = 65 steps
    arrival_open, _ = _arrive(_world(walls), (1.0, 2.0), (3.5, 3.5), _far_away(300))
    assert 0.9 * 65 <= arrival_open <= 65


def test_a_pedestrian_sweeping_the_room_catches_a_slow_robot():
    # a wall of pedestrians 0.6 m apart (r 0.3: no gap for a disc) sweeps the 4 m room
    # from x = 0 to 4 at 1 m/s: nowhere to hide, every way collides around step 5-20
    ys = np.arange(0.0, 4.01, 0.5)
    xs = np.arange(0, 101) * 0.2  # m after each step
    track = np.stack(
        [np.broadcast_to(xs[:, None], (101, ys.size)), np.broadcast_to(ys, (101, ys.size))], -1
    )
    arrival, trapped = _arrive(_world(), (3.0, 2.0), (3.9, 0.5), track)
    assert arrival == -1 and 5 <= trapped <= 20
    # a robot fast enough to reach its goal before the wave arrives is not trapped
    arrival, trapped = _arrive(_world(), (3.0, 2.0), (3.2, 2.0), track)
    assert arrival == 1 and trapped == -1


def test_heading_reach_by_hand():
    from jaxnav.eval.feasibility import heading_reach

    w = 2.84  # a burger's rad/s: pi / w = 1.106 s to face backwards
    ahead, side, behind = heading_reach(np.array([0.0, np.pi / 2, np.pi]), 2.0, V, w)
    assert ahead == pytest.approx(V * 2.0)
    # sideways: v * (sin(pi/2) / w + t - pi / (2 w)); behind: v * (t - (pi - 1) / w)
    assert side == pytest.approx(V * (1 / w + 2.0 - np.pi / (2 * w)))
    assert behind == pytest.approx(V * (2.0 - (np.pi - 1) / w))
    # before the heading can come within 90 degrees of a direction, none of it
    assert heading_reach(np.array([np.pi]), 0.5, V, w)[0] == 0.0
    arc = V * (np.sin(1.0) - np.sin(1.0 - w * 0.3)) / w  # still turning towards 1 rad
    np.testing.assert_allclose(heading_reach(np.array([1.0, -1.0]), 0.3, V, w), [arc, arc])
    assert heading_reach(np.array([3.0]), 1.0, V, np.inf)[0] == pytest.approx(V)


def test_a_robot_facing_away_must_turn_first():
    # 1 m behind the robot: holonomic 0.8 / 0.044 = 18.2 -> 19 steps; a burger turning in
    # place first (1.106 s) and driving 3.64 s needs 24, and the bound counts the arc
    start, goal = (2.0, 2.0), (1.0, 2.0)
    holonomic, _ = _arrive(_world(), start, goal, _far_away(60))
    diff, _ = _arrive(_world(), start, goal, _far_away(60), heading=0.0, max_w=2.84)
    facing, _ = _arrive(_world(), start, goal, _far_away(60), heading=np.pi, max_w=2.84)
    assert holonomic <= 19 and facing == holonomic
    assert holonomic + 2 <= diff <= 24


@pytest.fixture(scope="module")
def stage4_straight():
    """Six stage4 worlds driven by the straight-line baseline on the simulator."""
    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.evaluate import rollout_suite
    from jaxnav.eval.suites import get_suite, suite_env

    loaded = load_controller(baseline="straight")
    suite = get_suite("stage4")
    cfg = suite_env(suite, None, {"max_steps": 80})
    traj, _, _, _ = rollout_suite(loaded, cfg, suite.keys(6))
    return traj, cfg


def test_the_simulators_robots_stay_inside_the_reachable_sets(stage4_straight, tmp_path):
    """Soundness: a real diff-drive robot's every position before it collided lies in a
    cell of that step's set, and a real arrival is never earlier than the bound's."""
    from jaxnav.eval.feasibility import episode_arrival, success_ceiling, turn_limit

    t, cfg = stage4_straight
    max_w = turn_limit(cfg)  # a burger: forward-only diff drive
    assert max_w == pytest.approx(2.84)
    ceiling = success_ceiling(t, max_w=max_w)
    holonomic = success_ceiling(t)
    assert np.all(ceiling.arrival[ceiling.feasible] >= holonomic.arrival[ceiling.feasible])
    assert np.all(holonomic.feasible | ~ceiling.feasible)
    assert np.all(~t.success | (ceiling.feasible & (ceiling.arrival <= t.steps)))
    for e in range(t.num_episodes):
        sets: list = []
        episode_arrival(t, e, max_w=max_w, sets=sets)
        (origin, h), reach = sets[0], sets[1:]
        # positions after steps 0..k-1 of a robot that collided at step k (it stays put
        # then) or arrived; the sets stop where the bound stops looking
        last = int(t.steps[e, 0]) - (0 if t.success[e, 0] else 1)
        for k in range(min(last + 1, len(reach))):
            ix, iy = np.floor((t.pos[e, k, 0] - origin) / h).astype(int)
            assert reach[k][iy, ix], (e, k)
    from jaxnav.eval.pictures import plot_reachable

    png = plot_reachable(t, e, sets, [1, 10, len(reach) - 1], tmp_path / "reach.png", "x")
    assert png.stat().st_size > 1000
    assert 0.0 < ceiling.rate <= 1.0
    slower = success_ceiling(t, max_v=0.5 * V, max_w=max_w)
    assert np.all(slower.arrival[slower.feasible] >= ceiling.arrival[slower.feasible])


def test_eval_reports_the_ceiling_once_per_suite_and_only_where_it_applies(stage4_straight):
    import dataclasses
    from types import SimpleNamespace

    from jaxnav.eval.cli import _ceiling

    traj, cfg = stage4_straight
    res = SimpleNamespace(suite="stage4", env=cfg, traj=traj)
    cache: dict = {}
    first = _ceiling(res, cache)
    assert first is not None and len(cache) == 1
    assert first["success"] + first["trapped"] + first["too_far"] == pytest.approx(1.0)
    assert _ceiling(res, cache) is first  # a second controller on the same worlds
    crowd = dataclasses.replace(cfg.scenario, pedestrian_motion="policy")
    assert (
        _ceiling(
            SimpleNamespace(**{**vars(res), "env": dataclasses.replace(cfg, scenario=crowd)}), cache
        )
        is None
    )
    empty = dataclasses.replace(cfg.scenario, max_pedestrians=0, num_pedestrians=(0, 0))
    assert (
        _ceiling(
            SimpleNamespace(**{**vars(res), "env": dataclasses.replace(cfg, scenario=empty)}), cache
        )
        is None
    )
