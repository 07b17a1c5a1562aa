"""jaxnav.eval.metrics and jaxnav.eval.shortest_path on hand-made trajectories with
hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxnav.eval import metrics as M
from jaxnav.eval.shortest_path import (
    clearance_field,
    rasterize,
    shortest_path_length,
    shortest_paths,
)
from jaxnav.eval.trajectory import Trajectories
from jaxnav.sim.collision import KIND_AGENT, KIND_PILLAR, KIND_WALL

DT = 0.1


def polyline(*vertices: tuple[float, float], step: float = 0.05) -> np.ndarray:
    """(P, 2) points every ``step`` m along straight pieces through ``vertices`` (each
    piece's length a multiple of ``step``), constant speed."""
    pts = [np.asarray(vertices[0], float)]
    for a, b in zip(vertices[:-1], vertices[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        k = int(round(np.linalg.norm(b - a) / step))
        pts += [a + (b - a) * i / k for i in range(1, k + 1)]
    return np.stack(pts)


def empty_world(e: int = 1, bounds=(-10.0, -10.0, 10.0, 10.0)) -> dict[str, np.ndarray]:
    return {
        "segments": np.zeros((e, 0, 4)),
        "segment_mask": np.zeros((e, 0), bool),
        "circles": np.zeros((e, 0, 3)),
        "circle_mask": np.zeros((e, 0), bool),
        "bounds": np.tile(np.asarray(bounds, float), (e, 1)),
        "boxes": np.zeros((e, 0, 4)),
        "box_mask": np.zeros((e, 0), bool),
    }


def make_traj(
    paths: list[list[np.ndarray]],
    dt: float = DT,
    steps_total: int | None = None,
    success=None,
    collision_kind=None,
    max_v: float = 1.0,
    **per_step: np.ndarray,
) -> Trajectories:
    """Trajectories from positions: ``paths[e][n]`` (L, 2) is agent n's path in episode
    e (active for its L - 1 steps, then frozen). Every agent succeeds unless told, its
    goal is its last position. ``per_step`` overrides lidar_min, clearance, agent_gap or
    vel with (E, T, N) arrays."""
    e_count, n_count = len(paths), len(paths[0])
    t_count = steps_total or max(len(p) for ep in paths for p in ep) - 1
    pos = np.zeros((e_count, t_count + 1, n_count, 2))
    active = np.zeros((e_count, t_count, n_count), bool)
    for e, ep in enumerate(paths):
        for n, p in enumerate(ep):
            pos[e, : len(p), n] = p
            pos[e, len(p) :, n] = p[-1]
            active[e, : len(p) - 1, n] = True
    vel = np.where(active[..., None], np.diff(pos, axis=1) / dt, 0.0)
    shape = (e_count, t_count, n_count)
    fields = {
        "lidar_min": np.full(shape, 5.0),
        "clearance": np.full(shape, 1.0),
        "agent_gap": np.full(shape, np.inf),
        "vel": vel,
    }
    unknown = set(per_step) - set(fields) - {"shortest"}
    if unknown:
        raise KeyError(unknown)
    fields.update({k: np.asarray(v, float) for k, v in per_step.items() if k != "shortest"})
    ok = np.ones((e_count, n_count), bool) if success is None else np.asarray(success, bool)
    return Trajectories(
        dt=dt,
        pos=pos,
        theta=np.zeros((e_count, t_count + 1, n_count)),
        vel=fields["vel"],
        active=active,
        lidar_min=fields["lidar_min"],
        clearance=fields["clearance"],
        agent_gap=fields["agent_gap"],
        ped_pos=np.zeros((e_count, t_count + 1, 0, 2)),
        ped_radius=np.zeros((e_count, 0)),
        ped_mask=np.zeros((e_count, 0), bool),
        success=ok,
        collision_kind=(
            np.zeros((e_count, n_count), int)
            if collision_kind is None
            else np.asarray(collision_kind)
        ),
        steps=active.sum(axis=1),
        start=pos[:, 0],
        goal=np.stack([[p[-1] for p in ep] for ep in paths]),
        radius=np.full((e_count, n_count), 0.1),
        max_v=np.full((e_count, n_count), max_v),
        world=empty_world(e_count),
        shortest=per_step.get("shortest"),
    )


def one(path: np.ndarray, **kw) -> Trajectories:
    """A single agent in a single episode; per-step overrides given as (T,) lists."""
    for k in ("lidar_min", "clearance", "agent_gap"):
        if k in kw:
            kw[k] = np.asarray(kw[k], float).reshape(1, -1, 1)
    for k in ("success", "collision_kind", "shortest"):
        if k in kw:
            kw[k] = np.asarray(kw[k]).reshape(1, 1)
    return make_traj([[path]], **kw)


def value(traj: Trajectories, name: str) -> float:
    return float(M.episode_metrics(traj, [name])[name][0, 0])


# -- per-agent metrics -------------------------------------------------------------------


def test_straight_line_constant_speed():
    # 2 m along x in 40 steps of 0.05 m: 0.5 m/s for 4 s
    t = one(polyline((0, 0), (2, 0)), max_v=0.5)
    m = M.episode_metrics(t)
    assert m["path_length"][0, 0] == pytest.approx(2.0)
    assert m["extra_distance"][0, 0] == pytest.approx(0.0, abs=1e-12)
    assert m["time_to_goal"][0, 0] == pytest.approx(4.0)
    assert m["extra_time"][0, 0] == pytest.approx(0.0, abs=1e-12)  # 4 s - 2 m / 0.5 m/s
    assert m["sharp_turns_per_10m"][0, 0] == 0.0
    assert m["velocity_fluctuation"][0, 0] == pytest.approx(0.0, abs=1e-12)
    assert m["mean_abs_jerk"][0, 0] == pytest.approx(0.0, abs=1e-9)
    assert m["spl"][0, 0] == pytest.approx(1.0)  # no A* length: the straight line
    assert np.isnan(m["path_ratio_astar"][0, 0])  # no A* length
    assert m["success"][0, 0] == 1.0 and m["collision"][0, 0] == 0.0
    assert m["timeout"][0, 0] == 0.0 and m["stuck"][0, 0] == 0.0


def test_path_ratio_and_spl_use_the_shortest_path():
    t = one(polyline((0, 0), (2, 0)), shortest=1.6)
    assert value(t, "path_ratio_astar") == pytest.approx(2.0 / 1.6)
    assert value(t, "spl") == pytest.approx(1.6 / 2.0)
    t = one(polyline((0, 0), (2, 0)), shortest=np.nan)  # unknown: NaN / straight line
    assert np.isnan(value(t, "path_ratio_astar"))
    assert value(t, "spl") == pytest.approx(1.0)
    t = one(polyline((0, 0), (2, 0)), success=False)  # failure: SPL 0, ratio undefined
    assert value(t, "spl") == 0.0
    assert np.isnan(value(t, "path_ratio_astar")) and np.isnan(value(t, "path_length"))


def test_l_shaped_path():
    t = one(polyline((0, 0), (2, 0), (2, 2)), max_v=0.5)
    assert value(t, "path_length") == pytest.approx(4.0)
    assert value(t, "extra_distance") == pytest.approx(4.0 - 2.0 * math.sqrt(2.0))
    assert value(t, "extra_time") == pytest.approx(8.0 - 2.0 * math.sqrt(2.0) / 0.5)
    assert M.count_sharp_turns(t.pos[0, :, 0]) == 1
    assert value(t, "sharp_turns_per_10m") == pytest.approx(10.0 / 4.0)
    # the velocity jumps from (0.5, 0) to (0, 0.5) m/s: two of the 78 windows of 3 steps
    # see a second velocity difference of |b - a| = 0.5 sqrt(2), over dt^2
    assert value(t, "mean_abs_jerk") == pytest.approx(2 * 0.5 * math.sqrt(2) / DT**2 / 78)
    assert value(t, "velocity_fluctuation") == pytest.approx(0.0, abs=1e-12)


def test_zigzag_counts_every_corner():
    t = one(polyline((0, 0), (1, 1), (2, 0), (3, 1), (4, 0)))
    assert M.count_sharp_turns(t.pos[0, :, 0]) == 3
    assert value(t, "sharp_turns_per_10m") == pytest.approx(10.0 * 3 / (4 * math.sqrt(2)))


def test_sharp_turn_definition_on_arcs_and_wobbles():
    def arc(radius: float, angle: float, step: float) -> np.ndarray:
        a = np.linspace(0.0, angle, int(round(radius * angle / step)) + 1)
        return radius * np.stack([np.sin(a), 1.0 - np.cos(a)], -1)

    assert M.count_sharp_turns(arc(1.0, np.pi / 2, 0.02)) == 1  # 1 rad/m: one turn
    assert M.count_sharp_turns(arc(3.0, np.pi / 2, 0.02)) == 0  # 0.33 rad/m: gentle
    # drawn with 0.25 m chords the curvature sits at the chord ends only: still one turn
    assert M.count_sharp_turns(arc(1.0, np.pi / 2, 0.25)) == 1
    # a straight line with 2 mm of lateral noise is not turning
    rng = np.random.default_rng(0)
    wobble = polyline((0, 0), (3, 0), step=0.02) + rng.normal(0.0, 0.002, (151, 2))
    assert M.count_sharp_turns(wobble) == 0
    # a reversal is one turn
    assert M.count_sharp_turns(polyline((0, 0), (1, 0), (0, 0))) == 1
    assert M.count_sharp_turns(np.zeros((5, 2))) == 0  # standing still


def test_short_paths_have_no_turn_rate():
    t = one(polyline((0, 0), (0.5, 0)))
    assert np.isnan(value(t, "sharp_turns_per_10m"))


def test_velocity_fluctuation():
    # speeds alternate 0.4 / 0.6 m/s: mean 0.5, std 0.1
    steps = np.cumsum([0.0] + [0.04, 0.06] * 10)
    t = one(np.stack([steps, np.zeros_like(steps)], -1))
    assert value(t, "velocity_fluctuation") == pytest.approx(0.2)


def test_collision_episode_splits_kinds():
    path = polyline((0, 0), (1, 0))
    kinds = [[KIND_WALL, KIND_PILLAR, KIND_AGENT, 0, 0]]
    t = make_traj([[path] * 5], success=[[False, False, False, True, False]], collision_kind=kinds)
    m = M.episode_metrics(t)
    np.testing.assert_array_equal(m["collision"][0], [1, 1, 1, 0, 0])
    np.testing.assert_array_equal(m["collision/wall"][0], [1, 0, 0, 0, 0])
    np.testing.assert_array_equal(m["collision/pillar"][0], [0, 1, 0, 0, 0])
    np.testing.assert_array_equal(m["collision/agent"][0], [0, 0, 1, 0, 0])
    np.testing.assert_array_equal(m["collision/pedestrian"][0], [0, 0, 0, 0, 0])
    np.testing.assert_array_equal(m["collision/bounds"][0], [0, 0, 0, 0, 0])
    np.testing.assert_array_equal(m["timeout"][0], [0, 0, 0, 0, 1])
    np.testing.assert_array_equal(m["stuck"][0], m["timeout"][0])
    np.testing.assert_array_equal(m["success"][0], [0, 0, 0, 1, 0])
    # success-only metrics are NaN for the four failures
    assert np.isnan(m["time_to_goal"][0]).tolist() == [True, True, True, False, True]
    assert m["time_to_goal"][0, 3] == pytest.approx(2.0)


def test_timeout_goal_gap_is_the_closest_approach_of_timeouts_only():
    # three agents drive out to x = 1 m and back to 0.5 m (the minimum is mid-path);
    # goals at x = 1.5 (timeout), 1 (arrived) and 3 (collided); tolerance 0.2 m: the
    # timeout came within 0.5 - 0.2 m of its disc
    path = polyline((0, 0), (1, 0), (0.5, 0))
    t = make_traj([[path] * 3], success=[[False, True, False]], collision_kind=[[0, 0, KIND_WALL]])
    t.goal = np.array([[[1.5, 0.0], [1.0, 0.0], [3.0, 0.0]]])
    t.goal_tolerance = 0.2
    gap = M.episode_metrics(t, ["timeout_goal_gap"])["timeout_goal_gap"][0]
    assert gap[0] == pytest.approx(0.3)
    assert np.isnan(gap[1:]).all()
    # an agent that never ran (an absent robot slot) has no gap either
    t.steps = np.array([[0, 20, 20]])
    assert np.isnan(M.episode_metrics(t, ["timeout_goal_gap"])["timeout_goal_gap"]).all()


def test_no_progress_is_the_progress_check_over_driving_steps():
    # DT 0.1 s; each agent drives 1 m in 2 s at 0.5 m/s, then stands: its last window
    # starts when it passed x = 0.525 m, at 1.05 s
    def drive_then_stand(seconds: float) -> np.ndarray:
        stand = np.tile([1.0, 0.0], (int(seconds / DT), 1))
        return np.concatenate([polyline((0, 0), (1, 0)), stand])

    paths = [
        drive_then_stand(11.0),  # times out standing 11.95 s in its window: fires
        drive_then_stand(8.0),  # times out after 8.95 s: under the 10 s allowance
        drive_then_stand(11.0),  # the same, but it arrives at the end: fires all the same
        polyline((0, 0), (1, 0)),  # arrives at 2 s, then stands inactive: no check
    ]
    steps = max(len(p) for p in paths) - 1
    t = make_traj([paths], steps_total=steps, success=[[False, False, True, True]])
    fired = M.episode_metrics(t, ["no_progress"])["no_progress"][0]
    np.testing.assert_array_equal(fired, [1, 0, 1, 0])
    assert M.METRICS["no_progress"].kind == "rate"


def test_near_misses_discomfort_and_clearance_count_active_steps_only():
    # 5 active steps, then 3 more steps of the episode after the agent finished
    lidar = [1.0, 0.10, 0.149, 0.15, 0.5, 0.0, 0.0, 0.0]
    gap = [0.1, 0.3, 0.19, np.inf, 0.2, 0.0, 0.0, 0.0]
    clear = [0.3, 0.12, 0.25, 0.07, 0.4, -1.0, -1.0, -1.0]
    t = one(
        polyline((0, 0), (0.25, 0)), steps_total=8, lidar_min=lidar, agent_gap=gap, clearance=clear
    )
    assert value(t, "near_miss_frames") == 2.0  # 0.10 and 0.149 (0.15 is not < 0.15)
    assert value(t, "near_miss_rate") == pytest.approx(2 / 5)
    assert value(t, "discomfort") == pytest.approx(2 / 5)  # 0.1 and 0.19
    assert value(t, "min_clearance") == pytest.approx(0.07)


def test_episode_metrics_shapes_and_unknown_names():
    t = make_traj([[polyline((0, 0), (1, 1)), polyline((1, 0), (0, 0))]] * 3)
    m = M.episode_metrics(t)
    assert set(m) == set(M.METRICS)
    assert all(v.shape == (3, 2) for v in m.values())
    with pytest.raises(KeyError):
        M.episode_metrics(t, ["no_such_metric"])


def test_registering_a_metric_shows_up_everywhere():
    def mean_speed(traj: Trajectories) -> np.ndarray:
        """Mean speed over active steps (m/s)."""
        return M.path_length(traj) / (traj.steps * traj.dt)

    try:
        M.register_metric(
            "test/mean_speed", mean_speed, "m/s", over="success", higher_is_better=True
        )
        t = make_traj(
            [[polyline((0, 0), (1, 0)), polyline((0, 0), (2, 0))]], success=[[True, False]]
        )
        m = M.episode_metrics(t)
        assert m["test/mean_speed"][0, 0] == pytest.approx(0.5)
        assert np.isnan(m["test/mean_speed"][0, 1])  # over="success"
        agg = M.aggregate(m, t)
        assert agg["test/mean_speed"]["mean"] == pytest.approx(0.5)
        assert M.METRICS["test/mean_speed"].description.startswith("Mean speed")
        with pytest.raises(ValueError):
            M.register_metric("test/mean_speed", mean_speed, "m/s")
        with pytest.raises(ValueError):
            M.register_metric("test/bad", mean_speed, "m/s", over="some")
    finally:
        M.METRICS.pop("test/mean_speed", None)


# -- aggregation -----------------------------------------------------------------------


def test_wilson_interval_hand_computed():
    # 8 successes in 10: centre (0.8 + z^2/20) / (1 + z^2/10), half-width
    # z / (1 + z^2/10) * sqrt(0.8 * 0.2 / 10 + z^2 / 400), z = 1.96
    lo, hi = M.wilson_interval(0.8, 10)
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    t = make_traj([[polyline((0, 0), (1, 0))]] * 10, success=[[True]] * 8 + [[False]] * 2)
    agg = M.aggregate(M.episode_metrics(t, ["success", "collision"]), t)
    s = agg["success"]
    assert s["mean"] == pytest.approx(0.8) and s["n"] == 10 and s["n_eff"] == pytest.approx(10)
    assert (s["ci_low"], s["ci_high"]) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    # no collisions in 10: Wilson's upper bound z^2 / (n + z^2) = 0.2775
    c = agg["collision"]
    assert c["mean"] == 0.0 and c["ci_low"] == 0.0
    assert c["ci_high"] == pytest.approx(1.96**2 / (10 + 1.96**2), abs=1e-4)


def test_rate_intervals_are_clustered_by_episode():
    # two agents per episode with identical outcomes: the 20 agent-episodes carry
    # about the information of the 10 episodes. deff = [G/(G-1) sum R_g^2] /
    # [n/(n-1) sum r_i^2] = (10/9 * 4) / (20/19 * 2) = 2.111, n_eff = 20 / 2.111
    ok = [[True, True]] * 8 + [[False, False]] * 2
    t = make_traj([[polyline((0, 0), (1, 0))] * 2] * 10, success=ok)
    s = M.aggregate(M.episode_metrics(t, ["success"]), t)["success"]
    n_eff = 20 / ((10 / 9 * 4) / (20 / 19 * 2))
    assert s["n"] == 20 and s["n_eff"] == pytest.approx(n_eff)
    assert (s["ci_low"], s["ci_high"]) == pytest.approx(M.wilson_interval(0.8, n_eff))
    # wider than treating the 20 as independent
    lo20, hi20 = M.wilson_interval(0.8, 20)
    assert s["ci_low"] < lo20 and s["ci_high"] > hi20


def test_continuous_interval_and_time_percentiles():
    values = {"path_length": np.array([[1.0], [2.0], [3.0], [4.0]])}
    a = M.aggregate(values)["path_length"]
    # mean 2.5, s = sqrt(5/3), half-width 1.96 * s / 2
    half = M.Z95 * math.sqrt(5.0 / 3.0) / 2.0
    assert a["mean"] == pytest.approx(2.5) and a["n"] == 4
    assert (a["ci_low"], a["ci_high"]) == pytest.approx((2.5 - half, 2.5 + half))
    assert "p50" not in a
    times = {"time_to_goal": np.concatenate([np.arange(1.0, 11.0), [np.nan]])[:, None]}
    t = M.aggregate(times)["time_to_goal"]
    assert t["n"] == 10 and t["mean"] == pytest.approx(5.5)
    assert (t["p50"], t["p75"], t["p90"]) == pytest.approx((5.5, 7.75, 9.1))
    empty = M.aggregate({"time_to_goal": np.full((2, 2), np.nan)})["time_to_goal"]
    assert empty["n"] == 0 and np.isnan(empty["mean"]) and np.isnan(empty["p90"])
    # a distance registered with percentiles gets them too; a rate cannot
    gap = M.aggregate({"timeout_goal_gap": np.arange(1.0, 11.0)[:, None]})["timeout_goal_gap"]
    assert M.METRICS["timeout_goal_gap"].kind == "continuous" and gap["p90"] == pytest.approx(9.1)
    with pytest.raises(ValueError, match="percentiles"):
        M.register_metric("x_rate", lambda t: None, "fraction", kind="rate", percentiles=True)


def test_aggregate_every_builtin_and_summary_line():
    paths = [[polyline((0, 0), (2, 0), (2, 1)), polyline((3, 3), (1, 3))]] * 4
    kinds = [[0, 0], [0, KIND_WALL], [0, 0], [0, 0]]
    ok = [[True, True], [True, False], [True, True], [True, False]]
    t = make_traj(paths, success=ok, collision_kind=kinds)
    agg = M.aggregate(M.episode_metrics(t), t)
    assert set(agg) == set(M.METRICS)
    assert agg["success"]["mean"] == pytest.approx(0.75)
    assert M.failures_summary(agg) == "25.0% failures (12.5% collisions / 12.5% stuck)"
    fake = {"success": {"mean": 0.968}, "collision": {"mean": 0.02}, "stuck": {"mean": 0.012}}
    assert M.failures_summary(fake) == "3.2% failures (2.0% collisions / 1.2% stuck)"


def test_field_acceptance():
    def agg(**means: float) -> dict[str, dict[str, float]]:
        return {k: {"mean": v, "n": 10} for k, v in means.items()}

    good = agg(
        path_ratio_astar=1.10, sharp_turns_per_10m=3.0, velocity_fluctuation=0.1, collision=0.0
    )
    acc = M.field_acceptance(good, robust_delta=0.02)
    assert all(c["pass"] is True for c in acc.values())
    assert acc["path_vs_astar"] == {"value": 1.10, "threshold": 1.15, "pass": True}
    bad = agg(
        path_ratio_astar=1.20, sharp_turns_per_10m=8.0, velocity_fluctuation=0.25, collision=0.01
    )
    acc = M.field_acceptance(bad, robust_delta=0.05)
    assert all(c["pass"] is False for c in acc.values())
    # no A* lengths (n = 0) and no drift run: n/a
    missing = dict(good, path_ratio_astar={"mean": math.nan, "n": 0})
    acc = M.field_acceptance(missing)
    assert acc["path_vs_astar"]["pass"] == "n/a" and acc["robust_success"]["pass"] == "n/a"
    assert acc["collisions"]["pass"] is True


# -- shortest paths --------------------------------------------------------------------


def world(circles=(), segments=(), boxes=(), bounds=(0.0, 0.0, 4.0, 4.0)) -> dict:
    c = np.asarray(circles, float).reshape(-1, 3)
    s = np.asarray(segments, float).reshape(-1, 4)
    b = np.asarray(boxes, float).reshape(-1, 4)
    return {
        "segments": s,
        "segment_mask": np.ones(len(s), bool),
        "circles": c,
        "circle_mask": np.ones(len(c), bool),
        "bounds": np.asarray(bounds, float),
        "boxes": b,
        "box_mask": np.ones(len(b), bool),
    }


def around_pillar(d1: float, d2: float, phi: float, rho: float) -> float:
    """Tangent-arc-tangent length between points at d1 and d2 from a disc of radius rho,
    phi apart as seen from its centre."""
    arc = phi - math.acos(rho / d1) - math.acos(rho / d2)
    return math.sqrt(d1 * d1 - rho * rho) + math.sqrt(d2 * d2 - rho * rho) + rho * arc


def test_rasterize_inflates_every_obstacle_kind():
    res, r = 0.05, 0.15
    grid, origin = rasterize(world(), res, inflate=r)
    assert grid.shape == (80, 80) and origin.tolist() == [0.0, 0.0]
    # bounds: cells whose centre is within 0.15 m of the edge (centres 0.025 .. 0.125)
    assert grid[:, :3].all() and not grid[3:-3, 3:-3].any()
    # a pillar: about pi (r_p + r)^2 / res^2 blocked cells
    grid, _ = rasterize(world(circles=[(2.0, 2.0, 0.3)]), res, inflate=r)
    inner = grid[3:-3, 3:-3].sum()
    assert inner == pytest.approx(math.pi * 0.45**2 / res**2, rel=0.03)
    assert grid[40, 40] and not grid[40, 40 + 10]  # centre blocked, 0.525 m away free
    # a wall: a band 2 r wide (plus the rounded ends)
    grid, _ = rasterize(world(segments=[(1.0, 2.0, 3.0, 2.0)]), res, inflate=r)
    band = grid[3:-3, 3:-3].sum()
    assert band == pytest.approx((2.0 * 2 * r + math.pi * r * r) / res**2, rel=0.05)
    # a zero-radius wall still blocks the cells it crosses
    grid, _ = rasterize(world(segments=[(1.0, 0.0, 1.0, 4.0)]), res, inflate=0.0)
    assert grid[:, 19].all() or grid[:, 20].all()
    # a box, solid and inflated
    grid, _ = rasterize(world(boxes=[(1.0, 1.0, 2.0, 1.5)]), res, inflate=0.1)
    assert grid[25, 30] and grid[20 - 2, 30] and not grid[20 - 3, 30]


def test_astar_diagonal_in_an_open_arena_is_the_straight_line():
    pytest.importorskip("skimage")
    grid, origin = rasterize(world(), 0.05, inflate=0.15)
    start, goal = np.array([0.5, 0.4]), np.array([3.3, 2.1])  # 31 degrees: not grid-aligned
    length, path = shortest_path_length(grid, origin, 0.05, start, goal)
    assert length == pytest.approx(np.linalg.norm(goal - start), rel=0.01)
    assert path[0].tolist() == start.tolist() and path[-1].tolist() == goal.tolist()


@pytest.mark.parametrize(
    ("radius", "inflate", "start", "goal"),
    [(0.3, 0.15, (0.5, 2.0), (3.5, 2.0)), (0.2, 0.1, (1.0, 1.7), (3.1, 2.2))],
)
def test_astar_around_a_pillar_matches_tangent_arc_tangent(radius, inflate, start, goal):
    pytest.importorskip("skimage")
    w = world(circles=[(2.0, 2.0, radius)])
    s, g = np.array(start), np.array(goal)
    d1, d2 = np.linalg.norm(s - 2.0), np.linalg.norm(g - 2.0)
    phi = math.acos(np.dot(s - 2.0, g - 2.0) / (d1 * d2))
    exact = around_pillar(d1, d2, phi, radius + inflate)
    grid, origin = rasterize(w, 0.05, inflate=inflate)
    coarse, _ = shortest_path_length(grid, origin, 0.05, s, g)  # nearest-cell sight lines
    assert coarse == pytest.approx(exact, rel=0.02)
    field, _ = clearance_field(w, 0.05, inflate=inflate)
    fine, path = shortest_path_length(grid, origin, 0.05, s, g, clearance=field)
    assert fine == pytest.approx(exact, rel=0.003)
    # the path keeps clear of the inflated pillar (to a sliver of a cell)
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in zip(path[:-1], path[1:])])
    assert np.linalg.norm(dense - 2.0, axis=1).min() > radius + inflate - 0.005


def test_astar_blocked_start_snaps_and_walled_off_goal_is_nan():
    pytest.importorskip("skimage")
    grid, origin = rasterize(world(circles=[(2.0, 2.0, 0.3)]), 0.05, inflate=0.15)
    start = np.array([2.0, 2.0 + 0.45 - 0.01])  # 1 cm inside the inflated pillar
    length, path = shortest_path_length(grid, origin, 0.05, start, np.array([2.0, 3.5]))
    assert np.isfinite(length) and path[0].tolist() == start.tolist()
    assert length == pytest.approx(3.5 - start[1], abs=0.06)
    far_inside = np.array([2.0, 2.0])
    assert np.isnan(shortest_path_length(grid, origin, 0.05, far_inside, np.array([2, 3.5]))[0])
    # a wall across the arena
    w = world(segments=[(2.0, 0.0, 2.0, 4.0)])
    grid, origin = rasterize(w, 0.05, inflate=0.1)
    length, path = shortest_path_length(grid, origin, 0.05, np.array([1, 2]), np.array([3, 2]))
    assert np.isnan(length) and path is None


def test_shortest_paths_over_trajectories():
    pytest.importorskip("skimage")
    paths = [[polyline((0.5, 2.0), (3.5, 2.0)), polyline((0.5, 0.5), (3.5, 0.5))]] * 2
    t = make_traj(paths)
    t.world = {k: np.stack([v, v]) for k, v in world(circles=[(2.0, 2.0, 0.3)]).items()}
    t.radius = np.array([[0.15, 0.15], [0.15, 0.1]])
    lengths, got = shortest_paths(t, 0.05, return_paths=1)
    assert lengths.shape == (2, 2) and set(got) == {(0, 0), (0, 1)}
    exact = around_pillar(1.5, 1.5, math.pi, 0.45)
    assert lengths[:, 0] == pytest.approx([exact, exact], rel=0.003)
    assert lengths[:, 1] == pytest.approx([3.0, 3.0])  # clear line of sight
    t.shortest = lengths
    ratio = M.episode_metrics(t, ["path_ratio_astar"])["path_ratio_astar"]
    assert ratio[0, 0] == pytest.approx(3.0 / lengths[0, 0])
