"""What the policy-probe scripts share (``action_saturation.py``, ``stall_probe.py``,
``absent_on_arrival.py``, ``hide_beyond_goal.py``): their command line, and suites played
with perfect sensors and every step's observation kept. Imported from beside them
(``python benchmarks/X.py`` puts this folder on the path)."""

from __future__ import annotations

import argparse
from collections.abc import Iterator

from jaxnav.config import SensorConfig
from jaxnav.deploy import Policy, load_policy
from jaxnav.deploy.resolve import resolve_policy
from jaxnav.eval.controller import Loaded, load_controller
from jaxnav.eval.evaluate import SuiteResult, evaluate_suite
from jaxnav.eval.suites import get_suite


def probe_args(doc: str, suites: str, episodes: int, **floats: float) -> argparse.Namespace:
    """``--policy`` (a path or shipped name), ``--suites`` (comma-separated) and
    ``--episodes`` per suite, with the script's defaults, and a ``--name`` float option
    for each of ``floats`` (its default); ``doc`` the script's docstring."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--policy", default="multirobot-anyn")
    ap.add_argument("--suites", default=suites)
    ap.add_argument("--episodes", type=int, default=episodes)
    for name, default in floats.items():
        ap.add_argument(f"--{name}", type=float, default=default)
    return ap.parse_args()


def played_suites(
    loaded: Loaded, args: argparse.Namespace, obs_every: int = 0
) -> Iterator[SuiteResult]:
    """Each suite of ``args`` played by ``loaded`` (deterministic, perfect sensors, no
    A*), the observation of every ``obs_every``-th step kept in ``traj.obs`` (0: none)."""
    for name in args.suites.split(","):
        yield evaluate_suite(
            loaded,
            get_suite(name),
            args.episodes,
            astar=False,
            keep_paths=0,
            obs_every=obs_every,
            sensors=SensorConfig(),  # perfect sensors
        )


def observed_suites(args: argparse.Namespace) -> tuple[Policy, Iterator[SuiteResult]]:
    """The NumPy policy, and each suite of ``args`` played by it, the observation of
    every step kept (:func:`played_suites`)."""
    loaded = load_controller(policy=args.policy)
    return load_policy(resolve_policy(args.policy)), played_suites(loaded, args, obs_every=1)
