"""How many sharp turns the shortest path itself makes on each single-robot suite: the
reference the field-acceptance check "< 8 sharp turns per 10 m" is read against
(RESULTS "Pretrained policies", round 23).

    python benchmarks/turn_reference.py
    python benchmarks/turn_reference.py --suites rooms,corridor --episodes 200 --inflate 0.2

For the first ``--episodes`` frozen worlds of each suite (the worlds the model card
reports, ``seed=0``), as the policy ``--policy`` sees them (its robot radius), it plans
the taut shortest path on the static map (:func:`jaxnav.eval.plans.plan_path`, the
obstacles inflated by the radius plus ``--inflate`` m: 0 is the A* reference the
``path_ratio_astar`` metric divides by, 0.2 the plan ``route=astar`` follows) and counts
its sharp turns with the metric's own rule (:func:`jaxnav.eval.metrics.count_sharp_turns`)
over paths of at least 1 m, as ``sharp_turns_per_10m`` does. A path that only follows
the shortest way, with a turn in place at the start, scores this; a robot cannot score
much less without leaving the shortest path (it can round a corner once instead of in
two turns, but not skip it). The robot's initial heading is not part of the path, so the
turn towards the goal at the start is not counted here.

It prints a Markdown table: paths counted, mean sharp turns per 10 m [95% CI], the share
of paths at 8 or more, mean path length (m), and the seconds each suite took.
"""

from __future__ import annotations

import argparse
import time

SUITES = "random-obstacles,stage1,stage2,stage3,stage5,turtlebot3-world,rooms,corridor"


def suite_turns(loaded, suite, episodes: int, inflate: float) -> tuple[list[float], list[float]]:
    """Sharp turns per 10 m and length (m) of every planned path of at least
    :data:`jaxnav.eval.metrics.MIN_RATE_PATH` m in the first ``episodes`` worlds of
    ``suite`` (seed 0), each robot's radius plus ``inflate`` m off the obstacles."""
    import numpy as np

    from jaxnav.deploy.route import RouteSpec
    from jaxnav.eval.metrics import MIN_RATE_PATH, count_sharp_turns
    from jaxnav.eval.plans import initial_worlds, plan_path
    from jaxnav.eval.rollout import eval_env, static_world
    from jaxnav.eval.suites import suite_env

    env, params = eval_env(suite_env(suite, loaded.env))
    world, agents = initial_worlds(env, params, suite.keys(episodes, 0))
    maps = static_world(world, params.grids)
    spec = RouteSpec(inflate=inflate)
    rates, lengths = [], []
    for e in range(episodes):
        one, fields = {k: v[e] for k, v in maps.items()}, {}
        for n in range(np.shape(agents.pos)[1]):
            start, goal = np.asarray(agents.pos[e, n]), np.asarray(agents.goal[e, n])
            path = plan_path(one, start, goal, float(agents.radius[e, n]), spec, fields)
            length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            if length >= MIN_RATE_PATH:
                rates.append(10.0 * count_sharp_turns(path) / length)
                lengths.append(length)
    return rates, lengths


def main() -> None:
    import numpy as np

    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.metrics import MAX_SHARP_TURNS_PER_10M, Z95
    from jaxnav.eval.suites import get_suite

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default="turtlebot3-generalist", help="whose robot (radius)")
    p.add_argument("--suites", default=SUITES)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--inflate", type=float, default=0.0, help="margin beyond the radius (m)")
    args = p.parse_args()
    if args.episodes < 1:
        p.error("--episodes: at least 1")
    if args.inflate < 0:
        p.error("--inflate: a margin in m, at least 0")
    loaded = load_controller(policy=args.policy)
    print(f"shortest paths {args.inflate:g} m beyond the radius, {args.episodes} worlds a suite")
    print("| suite | paths | sharp turns / 10 m [95% CI] | share >= 8 | length (m) | s |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for name in args.suites.split(","):
        t0 = time.perf_counter()
        rates, lengths = suite_turns(loaded, get_suite(name), args.episodes, args.inflate)
        r = np.asarray(rates)
        half = Z95 * r.std(ddof=1) / np.sqrt(len(r)) if len(r) > 1 else float("nan")
        share = float(np.mean(r >= MAX_SHARP_TURNS_PER_10M)) if len(r) else float("nan")
        print(
            f"| {name} | {len(r)} | {r.mean():.2f} [{r.mean() - half:.2f}, {r.mean() + half:.2f}]"
            f" | {share:.3f} | {np.mean(lengths):.2f} | {time.perf_counter() - t0:.0f} |"
        )


if __name__ == "__main__":
    main()
