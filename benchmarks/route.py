"""Which route-following setting suits a single-robot policy (RESULTS "Pretrained
policies", rounds 18 and 19).

    python benchmarks/route.py                                 # the round-19 sweep
    python benchmarks/route.py --specs off,astar:2.5:0.2:0.1:90 --suites corridor,stage3
    python benchmarks/route.py --policy runs/x/policy.npz --seed 0   # the frozen suites
    python benchmarks/route.py --faults ""                     # round 18: clean only

It evaluates one policy (default the shipped ``turtlebot3-generalist``) with each route
setting (``off``, or ``astar:LOOKAHEAD[:INFLATE[:CLEAR[:ROTATE[:DEVIATION[:PURSUE]]]]]``
in m, m, m, degrees, m, degrees, as ``route=`` takes it: a shortest path on the static
map INFLATE off the obstacles, the carrot LOOKAHEAD ahead on it given as the goal where
the way is CLEAR of the scan and strays at most DEVIATION from the plan, a turn in place
where it lies more than ROTATE off the heading, the pursuit arc to it where its way is
clear (PURSUE); :mod:`jaxnav.deploy.route`) on each suite, perfect sensors, ``--seed 1``
by default: other worlds than the frozen ones the model card reports, so that the
setting is not chosen on the worlds it is judged on. It prints a Markdown table of
success / collision / timeout per episode, the 90th-percentile extra time (s) and the
mean sharp turns per 10 m (round 23), and the seconds each row took. With ``--faults``,
a second table: the change of success (points) under each sensor fault of the
robustness sweep on each of ``--fault-suites``, on the same worlds.

The setting chosen: those whose every fault costs at most :data:`FAULT_LIMIT` points
(issue 15's robustness target; added in round 19, after round 18's choice failed it),
then the collision-first rule of benchmarks/velocity_filter.py (``choose_safe``, fixed
in round 17): mean collisions at most the first row's plus 0.2 points, then the highest
mean success, ties within half a point broken by the lowest mean p90.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

SUITES = "random-obstacles,stage1,stage2,stage3,stage5,turtlebot3-world,rooms,corridor"
SPECS = ",".join(
    ["off", "astar:1.5:0.2:0.2:inf"]  # round 18's choice: the scan kept as clear as the plan
    + [f"astar:1.5:0.2:{c}:inf" for c in (0.1, 0.05)]
    + [f"astar:1.5:0.2:0.1:{r}" for r in (90, 60)]
)
FAULTS = "drift,offset,latency,combined"
FAULT_SUITES = "turtlebot3-world,random-obstacles"
FAULT_LIMIT = 5.0  # points of success a setting may lose to one fault on one suite


def _row(loaded, suites, episodes: int, seed: int, sensors) -> list:
    """Each suite's evaluation of ``loaded`` on the same worlds (``seed``)."""
    from jaxnav.eval.evaluate import evaluate_suite
    from jaxnav.eval.suites import get_suite

    return [
        evaluate_suite(loaded, get_suite(n), episodes, seed, sensors, astar=False) for n in suites
    ]


def main() -> None:
    import numpy as np
    from velocity_filter import choose_safe  # benchmarks/, the script's own folder

    from jaxnav.config import to_dict
    from jaxnav.deploy.route import parse_choice
    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.evaluate import COMBINED, paired_delta, perturbed_sensors

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default="turtlebot3-generalist")
    p.add_argument("--suites", default=SUITES)
    p.add_argument("--specs", default=SPECS, help="off or astar:L[:I[:C[:R[:D[:P]]]]] (route=)")
    p.add_argument("--faults", default=FAULTS, help="robustness-sweep faults, or empty")
    p.add_argument("--fault-suites", default=FAULT_SUITES)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    base = load_controller(policy=args.policy)
    sensors = lambda names: {"sensors": to_dict(perturbed_sensors(names))}  # noqa: E731
    suites = args.suites.split(",")
    faults = [f for f in args.faults.split(",") if f]
    fault_suites = args.fault_suites.split(",") if faults else []
    print(f"| route | {' | '.join(suites)} | s |")
    print(f"| --- |{' ---: |' * (len(suites) + 1)}")
    rows: dict[str, list[tuple[float, float, float]]] = {}
    worst: dict[str, float] = {}
    clean: dict[str, dict[str, np.ndarray]] = {}
    for text in args.specs.split(","):
        loaded = dataclasses.replace(base, route=parse_choice(text))
        t0, cells, rows[text] = time.perf_counter(), [], []
        for name, res in zip(suites, _row(loaded, suites, args.episodes, args.seed, sensors([]))):
            t = res.traj
            success, collision = float(t.success.mean()), float((t.collision_kind > 0).mean())
            p90 = float(np.nanpercentile(res.metrics["extra_time"], 90))
            turns = float(np.nanmean(res.metrics["sharp_turns_per_10m"]))
            timeout = max(1.0 - success - collision, 0.0)  # not -0.000 from rounding
            cells.append(
                f"{success:.3f} / {collision:.3f} / {timeout:.3f} / {p90:.1f} / {turns:.1f}"
            )
            rows[text].append((success, p90, collision))
            clean.setdefault(text, {})[name] = t.success
        print(f"| {text} | {' | '.join(cells)} | {time.perf_counter() - t0:.0f} |", flush=True)
    if faults:
        cols = [f"{n} {f}" for n in fault_suites for f in faults]
        print(f"\nΔ success (points) under each fault:\n\n| route | {' | '.join(cols)} | s |")
        print(f"| --- |{' ---: |' * (len(cols) + 1)}")
        for text in rows:
            loaded = dataclasses.replace(base, route=parse_choice(text))
            t0, delta = time.perf_counter(), {}
            for f in faults:
                names = list(COMBINED) if f == "combined" else [f]
                res = _row(loaded, fault_suites, args.episodes, args.seed, sensors(names))
                for n, r in zip(fault_suites, res):
                    base_s = clean[text].get(n)
                    if base_s is None:  # a fault suite outside --suites: its clean run
                        base_s = _row(loaded, [n], args.episodes, args.seed, sensors([]))[0]
                        base_s = clean[text][n] = base_s.traj.success
                    d = delta[f"{n} {f}"] = paired_delta(base_s, r.traj.success)["mean"]
                    worst[text] = min(worst.get(text, 0.0), d)
            out = " | ".join(f"{delta[c]:+.1f}" for c in cols)
            print(f"| {text} | {out} | {time.perf_counter() - t0:.0f} |", flush=True)
    kept = [k for k in rows if worst.get(k, 0.0) >= -FAULT_LIMIT]
    if not kept:
        print(f"\nno setting keeps every fault within {FAULT_LIMIT} points")
        return
    print(f"\nwithin {FAULT_LIMIT} points under every fault: {', '.join(kept)}")
    # the first row (off) stays the collision reference even where a fault drops it
    print(f"chosen: {choose_safe(rows, among=kept)}")


if __name__ == "__main__":
    main()
