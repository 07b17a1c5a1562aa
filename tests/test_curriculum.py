"""Curricula over world mixtures: scripted per-entry statistics give hand-computed
weights; a state saved mid-run continues exactly; a training run logs, checkpoints and
resumes them (PPO; SAC runs the same host loop and step statistics)."""

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import jaxnav
from jaxnav import distributed
from jaxnav.checkpoint import CheckpointDir
from jaxnav.config import CurriculumConfig
from jaxnav.curriculum import Curriculum, WorldMix, _capped
from jaxnav.runner import run_training


def _feed(c, n, s):
    """One update: n episodes and s successes per entry (no collisions)."""
    return c.update([n], [s], [[0.0] * len(n)])


def test_ladder_opens_stage_by_stage_and_rehearses_at_the_floor():
    c = Curriculum(CurriculumConfig("ladder", promote_at=0.8, window=10, floor=0.1), [1, 1, 2])
    np.testing.assert_allclose(c.weights, [1, 0, 0])
    np.testing.assert_allclose(_feed(c, [5, 0, 0], [5, 0, 0]), [1, 0, 0])  # window not full
    # 10 episodes, 9 successes: stage 0 mastered, stage 1 opens; stage 0 rehearsed at 0.1
    np.testing.assert_allclose(_feed(c, [5, 0, 0], [4, 0, 0]), [0.1, 0.9, 0])
    np.testing.assert_allclose(_feed(c, [1, 10, 0], [1, 7, 0]), [0.1, 0.9, 0])  # 0.7 < 0.8
    np.testing.assert_allclose(_feed(c, [1, 10, 0], [1, 10, 0]), [0.1, 0.1, 0.8])
    # stage 0 falls back below promote_at (its window: the newest update alone, 10
    # failures): it leaves the floor and shares the rest with the frontier, 1 : 2
    w = _feed(c, [10, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(w, [0.9 * 1 / 3, 0.1, 0.9 * 2 / 3])


def test_success_mode_weights_by_failure_with_a_floor():
    c = Curriculum(CurriculumConfig("success", window=4, floor=0.1), [1, 1, 1])
    np.testing.assert_allclose(c.weights, [1 / 3] * 3)
    w = _feed(c, [4, 4, 0], [4, 2, 0])  # success 1, 0.5, none yet (0)
    np.testing.assert_allclose(w, 0.1 + 0.7 * np.array([0, 0.5, 1]) / 1.5)
    w = _feed(c, [4, 4, 4], [4, 4, 4])  # all solved: the configured mix
    np.testing.assert_allclose(w, [1 / 3] * 3)


def test_success_mode_caps_an_entry_and_shares_its_excess():
    c = Curriculum(CurriculumConfig("success", window=4, floor=0.05, cap=0.4), [1, 1, 1, 1])
    w = _feed(c, [4, 4, 4, 4], [4, 4, 4, 0])  # only the last fails: 0.85 uncapped
    np.testing.assert_allclose(w, [0.2, 0.2, 0.2, 0.4])
    # the excess moves in proportion; an entry pushed over the cap gives again
    np.testing.assert_allclose(_capped(np.array([0.6, 0.3, 0.1]), 0.35), [0.35, 0.35, 0.3])


def test_a_saved_state_continues_exactly():
    rng = np.random.default_rng(0)
    cfg = CurriculumConfig("ladder", promote_at=0.6, window=20, floor=0.05)
    stats = [(rng.integers(0, 8, 4), rng.random(4)) for _ in range(60)]
    whole, first = Curriculum(cfg, [1, 2, 1, 1]), Curriculum(cfg, [1, 2, 1, 1])
    for n, r in stats[:30]:
        _feed(whole, n, np.floor(n * r)), _feed(first, n, np.floor(n * r))
    second = Curriculum(cfg, [1, 2, 1, 1])
    second.load_state_dict(json.loads(json.dumps(first.state_dict())))
    for n, r in stats[30:]:
        a, b = _feed(whole, n, np.floor(n * r)), _feed(second, n, np.floor(n * r))
        assert a.tolist() == b.tolist()
    assert whole.opened > 1  # the sequence did climb the ladder


# -- end to end ---------------------------------------------------------------------
# a 3 m goal tolerance: every episode succeeds at once, so the ladder climbs
_MIX = [
    "env.scenario.mix=[{name: stage1}, {name: stage2, max_circles: 4}]",
    "env.goal_tolerance=3.0",
    "env.lidar.num_beams=4",
    "train.curriculum={mode: ladder, window: 4, promote_at: 0.5, floor: 0.1}",
    "ppo.anneal_lr=false",
]


def _rows(run):
    rows = [json.loads(x) for x in (Path(run) / "metrics.jsonl").read_text().splitlines()]
    return [r for r in rows if r["kind"] == "train"]


def _weights(rows):
    return [[r[f"mix/{e}/weight"] for e in range(2)] for r in rows]


def test_training_logs_checkpoints_and_resumes_the_curriculum(tmp_path):
    run = tmp_path / "full"
    cfg = jaxnav.load_config("smoke.yaml", [f"train.run_dir={run}", *_MIX])
    assert run_training(cfg, run) == 0
    rows = _rows(run)
    w = _weights(rows)
    assert w[0] == [1.0, 0.0] and w[-1] != w[0]  # the ladder opened stage 1
    assert sum(r["mix/0/episodes"] for r in rows) > 0
    assert all(r["mix/1/episodes"] == 0 for r, wr in zip(rows, w) if wr[1] == 0)
    # what a resume from the first checkpoint (256 env steps, update 2) restores gives
    # the weights the uninterrupted run used next (updates 3 and 4)
    meta = json.loads((CheckpointDir(run / "checkpoints", 3).path(256) / "meta.json").read_text())
    mix = WorldMix.of(cfg, SimpleNamespace(weights=np.array([1.0, 1.0])), 1)
    mix.load(distributed.make_topology("all"), meta["mix"])
    assert mix.weights[0].tolist() == w[2] == w[3]
