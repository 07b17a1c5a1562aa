"""jaxnav.eval.pictures on a hand-built Trajectories: files are valid PNG / GIF, the
episode picker covers every outcome, PCA and the markdown table are exact."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from PIL import Image

from jaxnav.eval import pictures
from jaxnav.eval.pictures import (
    episode_outcomes,
    markdown_table,
    pca_2d,
    plot_comparison,
    plot_embedding,
    plot_trajectories,
    save_gif,
)
from jaxnav.eval.trajectory import Trajectories

E, T, N, M = 4, 30, 2, 2
DT = 0.2
RADIUS = 0.2


def _polyline(points: list[tuple[float, float]], k: int) -> np.ndarray:
    """(T+1, 2): ``k`` equal steps along the polyline, then frozen where it ends."""
    p = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.minimum(np.arange(T + 1), k) / k * s[-1]
    return np.stack([np.interp(u, s, p[:, 0]), np.interp(u, s, p[:, 1])], -1)


def _traj() -> Trajectories:
    """A 6 x 4 m arena, one wall, two pillars, one box, one pedestrian; episodes:
    0 success, 1 collision (wall), 2 timeout, 3 collision (pedestrian)."""
    a0_ok = [(0.5, 0.5), (2.5, 2.2), (5.5, 2.2)]
    a0_wall = [(0.5, 0.5), (2.75, 1.26)]  # straight at the goal, into the wall at x = 3
    a0_slow = [(0.5, 0.5), (2.0, 1.9), (2.6, 2.1)]
    a1_ok = [(0.5, 3.6), (3.6, 3.6), (3.6, 0.6), (5.5, 0.4)]
    a1_ped = [(0.5, 3.6), (3.6, 3.6), (3.6, 1.75)]  # meets the pedestrian at step 16
    # (waypoints, steps, success, kind) per (episode, agent)
    plan = [
        [(a0_ok, 24, True, 0), (a1_ok, 26, True, 0)],
        [(a0_wall, 12, False, 1), (a1_ok, 26, True, 0)],
        [(a0_slow, 30, False, 0), (a1_ok, 26, True, 0)],
        [(a0_ok, 24, True, 0), (a1_ped, 16, False, 4)],
    ]
    pos = np.zeros((E, T + 1, N, 2))
    steps = np.zeros((E, N), int)
    success = np.zeros((E, N), bool)
    kind = np.zeros((E, N), int)
    for e, agents in enumerate(plan):
        for n, (pts, k, ok, kd) in enumerate(agents):
            pos[e, :, n] = _polyline(pts, k)
            steps[e, n], success[e, n], kind[e, n] = k, ok, kd
    d = np.diff(pos, axis=1)
    theta = np.arctan2(d[..., 1], d[..., 0])
    theta = np.concatenate([theta, theta[:, -1:]], axis=1)
    ped = np.zeros((E, T + 1, M, 2))
    ped[:, :, 0, 0] = np.linspace(5.5, 2.0, T + 1)
    ped[:, :, 0, 1] = 1.5
    tile = lambda x: np.broadcast_to(np.asarray(x, float), (E, *np.shape(x))).copy()
    world = {
        "segments": tile([[3.0, 0.0, 3.0, 1.6], [0, 0, 0, 0]]),
        "segment_mask": tile([1, 0]).astype(bool),
        "circles": tile([[1.5, 3.0, 0.3], [4.5, 1.0, 0.35], [0, 0, 0]]),
        "circle_mask": tile([1, 1, 0]).astype(bool),
        "bounds": tile([0.0, 0.0, 6.0, 4.0]),
        "boxes": tile([[4.5, 2.8, 5.3, 3.3]]),
        "box_mask": tile([1]).astype(bool),
    }
    active = np.arange(T)[None, :, None] < steps[:, None, :]
    return Trajectories(
        dt=DT,
        pos=pos,
        theta=theta,
        vel=d / DT,
        active=active,
        lidar_min=np.full((E, T, N), 1.0),
        clearance=np.full((E, T, N), 0.5),
        agent_gap=np.full((E, T, N), np.inf),
        ped_pos=ped,
        ped_radius=tile([0.25, 0.25]),
        ped_mask=tile([1, 0]).astype(bool),
        success=success,
        collision_kind=kind,
        steps=steps,
        start=pos[:, 0].copy(),
        goal=np.broadcast_to([[5.5, 2.2], [5.5, 0.4]], (E, N, 2)).copy(),
        radius=np.full((E, N), RADIUS),
        max_v=np.full((E, N), 0.5),
        world=world,
    )


def _png(path) -> tuple[int, int]:
    assert path.exists() and path.stat().st_size > 0
    with Image.open(path) as im:
        assert im.format == "PNG"
        return im.size


def test_kind_names_match_the_simulator():
    from jaxnav.sim.collision import KIND_NAMES

    assert pictures._KIND_NAMES == KIND_NAMES


def test_outcomes_and_episode_picker():
    assert episode_outcomes(_traj()) == [
        "success",
        "collision (wall)",
        "timeout",
        "collision (pedestrian)",
    ]
    labels = ["success"] * 10 + ["timeout"] * 5 + ["collision (wall)"] * 5
    picked = pictures._pick_episodes(labels, 6)
    assert len(picked) == 6
    assert [labels[e] for e in picked].count("success") == 3
    assert {labels[e] for e in picked} == {"success", "timeout", "collision (wall)"}
    # one failure only: the successes take the free slots
    assert len(pictures._pick_episodes(["success"] * 10 + ["timeout"], 6)) == 6


def test_trajectory_grid_is_a_png(tmp_path):
    traj = _traj()
    out = plot_trajectories(traj, tmp_path / "grid.png", title="synthetic suite")
    assert out == tmp_path / "grid.png"
    w, h = _png(out)
    assert w > 600 and h > 300
    astar = {(1, 0): np.array([[0.5, 0.5], [3.3, 1.9], [5.5, 2.2]])}
    one = plot_trajectories(
        traj, tmp_path / "one.png", episodes=[1], astar_paths=astar, goal_tolerance=0.3
    )
    _png(one)


def test_gif_has_one_frame_per_step(tmp_path):
    traj = _traj()
    out = save_gif(traj, 1, tmp_path / "ep.gif", fps=10, stride=3)
    assert out.stat().st_size > 0
    end = int(traj.steps[1].max())  # 26: the last robot's finish
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(range(0, end + 1, 3)) + 1  # + the final frame
        assert min(im.size) > 200


def test_pca_finds_the_long_axis():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(500, 3)) * [5.0, 1.0, 0.1] @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    z, ratio = pca_2d(x, standardize=False)
    assert z.shape == (500, 2)
    assert ratio[0] > 0.9 and ratio[0] + ratio[1] > 0.99
    assert abs(np.std(z[:, 0]) - 5.0) < 0.5
    z1, r1 = pca_2d(np.arange(5.0)[:, None])  # a single feature: second axis is zero
    assert np.all(z1[:, 1] == 0) and r1[1] == 0


def test_embedding_handles_nan_time_to_impact(tmp_path, monkeypatch):
    rng = np.random.default_rng(1)
    p = 400
    obs = rng.normal(size=(p, 6))
    labels = np.array(["success", "collision (wall)", "timeout", "collision (agent)"] * (p // 4))
    tti = np.where(np.char.startswith(labels, "collision"), rng.uniform(0, 3, p), np.nan)
    obs[0, 2] = np.inf  # dropped, not fatal
    _png(plot_embedding(obs, labels, tti, tmp_path / "emb.png", max_points=150))
    # int labels, no impact at all
    ints = np.arange(p) % 3
    _png(plot_embedding(obs, ints, np.full(p, np.nan), tmp_path / "emb_int.png"))
    with pytest.raises(ValueError):
        plot_embedding(obs, labels[:-1], tti, tmp_path / "bad.png")
    monkeypatch.setitem(sys.modules, "sklearn", None)
    monkeypatch.setitem(sys.modules, "sklearn.manifold", None)
    with pytest.raises(ImportError, match=r'pip install "jaxnav\[eval\]"'):
        plot_embedding(obs, labels, tti, tmp_path / "tsne.png", method="tsne")


def _ci(m: float, half: float) -> dict:
    return {"mean": m, "ci_low": m - half, "ci_high": m + half}


def test_comparison_chart(tmp_path):
    rows = []
    for ci, c in enumerate(["ppo", "orca", "dwa"]):
        for si, s in enumerate(["open/sparse", "open/dense", "crowd/peds4"]):
            rows.append(
                {
                    "controller": c,
                    "suite": s,
                    "success": _ci(0.9 - 0.1 * ci - 0.1 * si, 0.03),
                    "collision": _ci(0.05 + 0.05 * ci + 0.05 * si, 0.02),
                    "extra_time": None if (c, s) == ("dwa", "crowd/peds4") else _ci(1 + si, 0.3),
                }
            )
    w, h = _png(plot_comparison(rows, tmp_path / "cmp.png", title="controllers"))
    assert w > 800 and h > 400


def test_markdown_table_exact():
    rows = [
        {
            "suite": "open/sparse",
            "success": {"mean": 0.98234, "ci_low": 0.9731, "ci_high": 0.98849},
            "extra_time": {"mean": 1.25, "ci_low": 1.0, "ci_high": 1.5},
        },
        {"suite": "crowd", "success": 0.5, "extra_time": {"mean": float("nan")}},
    ]
    got = markdown_table(rows, ["success", "extra_time"], {"extra_time": "s"}, digits=3)
    assert got == (
        "| suite | success | extra_time (s) |\n"
        "| --- | ---: | ---: |\n"
        "| open/sparse | 0.982 [0.973, 0.988] | 1.250 [1.000, 1.500] |\n"
        "| crowd | 0.500 | – |\n"
    )
