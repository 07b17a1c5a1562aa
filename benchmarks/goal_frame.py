"""Which goal-frame bearing suits a holonomic policy (RESULTS "Pretrained policies",
round 16).

    python benchmarks/goal_frame.py --probe-only                  # open space, NumPy
    python benchmarks/goal_frame.py --bearings none,30,-60 --suites crossing-4,circle-10
    python benchmarks/goal_frame.py --policy runs/x/policy.npz

The probe puts the policy (default the shipped ``multirobot-anyn``) at rest in open space
(every beam at max range, no neighbours), its goal 1, 3 or 6 m away at 24 bearings, as
three robots (radius 0.2 / 0.5 / 0.8 m, top speed 0.5 / 1.0 / 1.5 m/s), and prints for
each frame how far the commanded direction is off the goal's: mean and worst (degrees).
``none`` is the robot's own frame, where the error depends on the goal's bearing.

The sweep evaluates the policy, behind its own velocity filter, in each frame on each
suite, with ``--seed 1`` by default: other worlds than the frozen ones its model card
reports, so that the bearing is not chosen on the worlds it is judged on. It prints a
Markdown table of success / collision / 90th-percentile extra time (s) per robot-episode
(perfect sensors, ``env.dynamics=cadrl``), and the seconds each row took. Then the frame
it chooses, by a rule fixed before any sweep ran: the highest mean success over the
suites; among the frames within one point of it, the lowest mean 90th-percentile extra
time. ``python -m jaxnav.export ... goal_frame=B`` records the choice.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

SUITES = "crossing-4,crossing-10,circle-20,crowd-10"
BEARINGS = "none,-150,-120,-90,-60,-30,0,30,60,90,120,150,180"
TIE = 0.01  # success within one point of the best is a tie, broken by extra time


def _bearing(text: str) -> float | None:
    return None if text == "none" else math.radians(float(text))


def probe(policy: str, bearings: list[str]) -> None:
    import numpy as np

    from jaxnav.deploy import ObservationBuilder, load_policy
    from jaxnav.deploy.goal_frame import in_goal_frame

    pol = load_policy(policy)
    o = pol.meta["observation"]
    goals = [
        (d * math.cos(b), d * math.sin(b))
        for d in (1.0, 3.0, 6.0)
        for b in np.linspace(-math.pi, math.pi, 24, endpoint=False) + 0.05
    ]
    scan = np.full(o["num_beams"], float(o["lidar_max_range"]))
    robots = [ObservationBuilder(pol.meta, r, v) for r, v in ((0.2, 0.5), (0.5, 1.0), (0.8, 1.5))]
    obs = np.stack([b.build(scan, g, (0.0, 0.0)) for b in robots for g in goals])
    goals = goals * len(robots)
    print("| frame (goal bearing, deg) | mean heading error (deg) | worst (deg) |")
    print("| --- | ---: | ---: |")
    for text in bearings:
        b = _bearing(text)
        a = (
            pol.raw_action(obs)
            if b is None
            else in_goal_frame(pol.raw_action, obs, o["slices"], o["num_beams"], b)
        )
        want = np.arctan2([g[1] for g in goals], [g[0] for g in goals])
        err = np.degrees(np.angle(np.exp(1j * (np.arctan2(a[:, 1], a[:, 0]) - want))))
        print(f"| {text} | {np.mean(err):+.1f} | {np.max(np.abs(err)):.1f} |")


def choose(rows: dict[str, list[tuple[float, float]]]) -> str:
    """The chosen frame of ``rows`` {frame: [(success, p90 extra time s) per suite]}: the
    highest mean success, ties (within :data:`TIE`) to the lowest mean extra time."""
    import numpy as np

    success = {b: float(np.mean([r[0] for r in v])) for b, v in rows.items()}
    best = max(success.values())
    tied = [b for b in rows if success[b] >= best - TIE]
    return min(tied, key=lambda b: float(np.nanmean([r[1] for r in rows[b]])))


def sweep(policy: str, suites: list[str], bearings: list[str], episodes: int, seed: int) -> str:
    from velocity_filter import sweep_rows  # benchmarks/, the script's own folder

    from jaxnav.eval.controller import load_controller

    base = load_controller(policy=policy)
    variants = {b: dataclasses.replace(base, goal_frame=_bearing(b)) for b in bearings}
    chosen = choose(sweep_rows(variants, suites, episodes, seed, "frame (deg)"))
    print(f"\nchosen: {chosen}")
    return chosen


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default="multirobot-anyn")
    p.add_argument("--suites", default=SUITES)
    p.add_argument("--bearings", default=BEARINGS, help="degrees, or none (the robot's frame)")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--probe-only", action="store_true")
    args = p.parse_args()
    bearings = args.bearings.split(",")
    probe(args.policy, bearings)
    if not args.probe_only:
        print()
        sweep(args.policy, args.suites.split(","), bearings, args.episodes, args.seed)


if __name__ == "__main__":
    main()
