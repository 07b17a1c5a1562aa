"""Rolling episode statistics, the progress text and the learning-curve plot, on
hand-made metrics rows (no training)."""

import json

import pytest

from jaxnav.plots import plot_learning_curves, rolling_of
from jaxnav.train_log import ROLLING_KEYS, RollingEpisodes, postfix, rolling_values


def _row(update, episodes, ret=None, success=None, collision=None, timeout=None, length=None):
    return {
        "kind": "train",
        "seed": 0,
        "update": update,
        "env_steps": 100 * update,
        "episodes": episodes,
        "return": ret,
        "success": success,
        "collision": collision,
        "timeout": timeout,
        "length": length,
    }


ROWS = [
    _row(1, 0),  # nothing finished yet
    _row(2, 2, 1.0, 0.5, 0.5, 0.0, 10.0),
    _row(3, 1, 4.0, 1.0, 0.0, 0.0, 4.0),
    _row(4, 0),  # no episode in this update: the window keeps its values
    _row(5, 3, 0.0, 0.0, 1 / 3, 2 / 3, 6.0),
    _row(6, 5, 2.0, 0.4, 0.2, 0.4, 8.0),
]


def test_rolling_window_hand_computed():
    got = rolling_values(ROWS, window=4)
    assert got[0] == dict.fromkeys(ROLLING_KEYS)
    # update 2 alone: 2 episodes
    assert got[1] == pytest.approx(
        {
            "rolling/return": 1.0,
            "rolling/success": 0.5,
            "rolling/collision": 0.5,
            "rolling/timeout": 0.0,
            "rolling/length": 10.0,
        }
    )
    # updates 2-3: 3 episodes, returns 1 + 1 + 4, lengths 10 + 10 + 4
    want3 = {
        "rolling/return": 6 / 3,
        "rolling/success": 2 / 3,
        "rolling/collision": 1 / 3,
        "rolling/timeout": 0.0,
        "rolling/length": 24 / 3,
    }
    assert got[2] == pytest.approx(want3)
    assert got[3] == pytest.approx(want3)
    # update 5 brings 6 episodes; without update 2 there are still 4 >= window: it goes.
    # updates 3 + 5: returns 4 + 0, collisions 0 + 1, timeouts 0 + 2, lengths 4 + 18
    assert got[4] == pytest.approx(
        {
            "rolling/return": 4 / 4,
            "rolling/success": 1 / 4,
            "rolling/collision": 1 / 4,
            "rolling/timeout": 2 / 4,
            "rolling/length": 22 / 4,
        }
    )
    # update 6's 5 episodes fill the window alone: updates 3 and 5 go
    assert got[5] == pytest.approx(
        {
            "rolling/return": 2.0,
            "rolling/success": 0.4,
            "rolling/collision": 0.2,
            "rolling/timeout": 0.4,
            "rolling/length": 8.0,
        }
    )


def test_rolling_window_larger_than_the_run_averages_everything():
    win = RollingEpisodes(window=100)
    for r in ROWS:
        values = win.add(r)
    assert win.episodes == 11
    assert values["rolling/return"] == pytest.approx((2 + 4 + 0 + 10) / 11)
    assert values["rolling/success"] == pytest.approx((1 + 1 + 0 + 2) / 11)


def test_progress_text_keeps_the_last_value_without_finished_episodes():
    got = rolling_values(ROWS, window=4)
    assert postfix(1234.0, got[0]) == "sps=1,234 ret=- succ=- coll=-"
    # update 4 finished no episode: the bar still shows updates 2-3
    assert postfix(1234.0, got[3]) == "sps=1,234 ret=2 succ=0.667 coll=0.333"


def test_plot_computes_rolling_values_for_rows_without_them(tmp_path):
    # a metrics file from before the rolling keys, with an evaluation row
    ev = {"kind": "eval", "seed": 0, "update": 6, "env_steps": 600, "eval/success": 0.5}
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in [*ROWS, ev]))
    assert rolling_of(ROWS, window=4) == rolling_values(ROWS, window=4)
    logged = [dict(r, **v) for r, v in zip(ROWS, rolling_values(ROWS))]
    logged[-1]["rolling/return"] = 123.0  # logged values are taken as they are
    assert rolling_of(logged)[-1]["rolling/return"] == 123.0
    out = plot_learning_curves([tmp_path], tmp_path / "curves.png", window=4)
    assert out.stat().st_size > 0
