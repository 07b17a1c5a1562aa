"""A policy's suites with the lidar returns beyond its goal hidden, closed loop
(benchmarks/RESULTS.md, "Pretrained policies", round 10).

    python benchmarks/hide_beyond_goal.py --policy multirobot-anyn \
        --suites crossing-1,crossing-2,crossing-4

Plays each suite twice (perfect sensors, deterministic policy, ``--episodes`` episodes):
with the policy's lidar returns beyond its goal kept and hidden
(``env.observation.hide_beyond_goal`` 0 and ``--cone`` degrees, whatever the policy was
exported with): each beam within ``--cone`` degrees of the goal bearing that reads
farther than the goal distance plus the robot's own radius reads max range, in every
stacked frame (:func:`jaxnav.sim.observation.hide_beyond_goal`). What lies beyond the
goal cannot be hit on the way to it; the rest of the observation is kept. Prints
success, collision, timeout and ``no_progress`` per suite for both.

The stall probe (``stall_probe.py``) found the multi-robot policy of round 2 standing
still in front of goals that lie toward its nearest return; this measures what hiding
those returns does over whole episodes. ``python -m jaxnav.eval ...
env.observation.hide_beyond_goal=DEG`` runs one setting through the full evaluation.
"""

from __future__ import annotations

import dataclasses

from policy_probe import played_suites, probe_args

from jaxnav.eval.controller import Loaded, load_controller

COLUMNS = ("success", "collision", "timeout", "no_progress")


def hiding(loaded: Loaded, degrees: float) -> Loaded:
    """``loaded`` run with ``env.observation.hide_beyond_goal = degrees``."""
    obs = dataclasses.replace(loaded.env.observation, hide_beyond_goal=degrees)
    env = dataclasses.replace(loaded.env, observation=obs)
    name = f"{loaded.name}, beyond goal " + (f"hidden ({degrees:g} deg)" if degrees else "kept")
    return dataclasses.replace(loaded, name=name, env=env)


def main() -> None:
    args = probe_args(__doc__, "crossing-1,crossing-2,crossing-4", 100, cone=45.0)
    loaded = load_controller(policy=args.policy)
    print(f"{'controller':<52} {'suite':<12} " + " ".join(f"{c:>11}" for c in COLUMNS))
    for ctl in (hiding(loaded, 0.0), hiding(loaded, args.cone)):
        for res in played_suites(ctl, args):
            a = res.aggregate
            cells = " ".join(f"{a[c]['mean']:>11.3f}" for c in COLUMNS)
            print(f"{ctl.name:<52} {res.suite:<12} {cells}", flush=True)


if __name__ == "__main__":
    main()
