"""The short evaluation a shipped policy's model card records and CI repeats.

A few suites, few episodes, perfect sensors, no A*: seconds, deterministic (a suite's
episode ``i`` always comes from the same key). ``tests/test_policies.py`` checks that
today's simulator still lands inside the 95% interval the card recorded, so a change
that silently breaks a shipped policy fails CI.
"""

from __future__ import annotations

from pathlib import Path


def short_check(policy: str | Path, suite: str, episodes: int) -> dict:
    """Success / collision of ``policy`` (a path or shipped name) on the first
    ``episodes`` worlds of ``suite`` with perfect sensors.

    Returns:
        {"suite", "episodes", "success", "ci_low", "ci_high", "collision"} (rates per
        agent-episode; the interval is the 95% Wilson interval of ``success``).
    """
    from jaxnav.config import SensorConfig
    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.evaluate import evaluate_suite
    from jaxnav.eval.suites import get_suite

    loaded = load_controller(policy=str(policy))
    res = evaluate_suite(
        loaded, get_suite(suite), episodes, astar=False, keep_paths=0, sensors=SensorConfig()
    )
    s, c = res.aggregate["success"], res.aggregate["collision"]
    return {
        "suite": suite,
        "episodes": episodes,
        "success": round(float(s["mean"]), 4),
        "ci_low": round(float(s["ci_low"]), 4),
        "ci_high": round(float(s["ci_high"]), 4),
        "collision": round(float(c["mean"]), 4),
    }
