"""The short evaluation a shipped policy's model card records and CI repeats.

A few suites, few episodes, perfect sensors, no A*: seconds, deterministic (a suite's
episode ``i`` always comes from the same key). ``tests/test_policies.py`` checks that
today's simulator still gives the card's success and collision rates (to within
:func:`tolerance`: floating point may flip an episode or two on another machine) and
lands inside the card's 95% interval, so a change that silently breaks (or improves)
a shipped policy fails CI until its card is remade.
"""

from __future__ import annotations

from pathlib import Path


def short_check(policy: str | Path, suite: str, episodes: int) -> dict:
    """Success / collision of ``policy`` (a path or shipped name) on the first
    ``episodes`` worlds of ``suite`` with perfect sensors.

    Returns:
        {"suite", "episodes", "agents", "success", "ci_low", "ci_high", "collision"}
        (rates per agent-episode; the interval is the 95% Wilson interval of
        ``success``).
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
        "agents": int(res.traj.num_agents),
        "success": round(float(s["mean"]), 4),
        "ci_low": round(float(s["ci_low"]), 4),
        "ci_high": round(float(s["ci_high"]), 4),
        "collision": round(float(c["mean"]), 4),
    }


def tolerance(check: dict) -> float:
    """How far a rerun's rates may move from the recorded ones: two agent-episodes."""
    return 2.0 / (check["episodes"] * check["agents"]) + 1e-9
