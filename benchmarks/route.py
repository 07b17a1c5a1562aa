"""Which route-following setting suits a single-robot policy (RESULTS "Pretrained
policies", round 18).

    python benchmarks/route.py                                 # the round-18 sweep
    python benchmarks/route.py --specs off,astar:2.5:0.1 --suites corridor,stage3
    python benchmarks/route.py --policy runs/x/policy.npz --seed 0   # the frozen suites

It evaluates one policy (default the shipped ``turtlebot3-generalist``) with each route
setting (``off``, or ``astar:LOOKAHEAD:INFLATE`` in m: a shortest path on the static
map, the carrot LOOKAHEAD ahead on it given as the goal; :mod:`jaxnav.deploy.route`) on
each suite, perfect sensors, ``--seed 1`` by default: other worlds than the frozen ones
the model card reports, so that the setting is not chosen on the worlds it is judged
on. It prints a Markdown table of success / collision / timeout per episode and the
seconds each row took, then the setting chosen by the collision-first rule of
benchmarks/velocity_filter.py (``choose_safe``, fixed in round 17): mean collisions at
most the first row's plus 0.2 points, then the highest mean success, ties within half
a point broken by the lowest mean 90th-percentile extra time.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

SUITES = "random-obstacles,stage1,stage2,stage3,stage5,turtlebot3-world,rooms,corridor"
SPECS = ",".join(
    ["off"] + [f"astar:{a}:{m}" for m in (0.1, 0.2) for a in (1.5, 2.5, 3.5)] + ["astar:2.5:0.3"]
)


def main() -> None:
    import numpy as np
    from velocity_filter import choose_safe  # benchmarks/, the script's own folder

    from jaxnav.config import SensorConfig, to_dict
    from jaxnav.deploy.route import parse_choice
    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.evaluate import evaluate_suite
    from jaxnav.eval.suites import get_suite

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default="turtlebot3-generalist")
    p.add_argument("--suites", default=SUITES)
    p.add_argument("--specs", default=SPECS, help="off or astar:LOOKAHEAD:INFLATE (m)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    base = load_controller(policy=args.policy)
    perfect = {"sensors": to_dict(SensorConfig())}
    suites = args.suites.split(",")
    print(f"| route | {' | '.join(suites)} | s |")
    print(f"| --- |{' ---: |' * (len(suites) + 1)}")
    rows: dict[str, list[tuple[float, float, float]]] = {}
    for text in args.specs.split(","):
        loaded = dataclasses.replace(base, route=parse_choice(text))
        cells, rows[text], t0 = [], [], time.perf_counter()
        for name in suites:
            res = evaluate_suite(
                loaded, get_suite(name), args.episodes, args.seed, perfect, astar=False
            )
            t = res.traj
            success, collision = float(t.success.mean()), float((t.collision_kind > 0).mean())
            timeout = 1.0 - success - collision
            p90 = float(np.nanpercentile(res.metrics["extra_time"], 90))
            cells.append(f"{success:.3f} / {collision:.3f} / {timeout:.3f}")
            rows[text].append((success, p90, collision))
        print(f"| {text} | {' | '.join(cells)} | {time.perf_counter() - t0:.0f} |", flush=True)
    print(f"\nchosen: {choose_safe(rows)}")


if __name__ == "__main__":
    main()
