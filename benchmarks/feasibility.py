"""How much success can any controller reach on a suite with moving obstacles? A sound
upper bound beside what real controllers reach on the same worlds (RESULTS round 20).

    python benchmarks/feasibility.py                                # stage4 and replay
    python benchmarks/feasibility.py --suites stage4 --episodes 50 --controllers stand
    python benchmarks/feasibility.py --speeds 0.22,0.5,1.0          # a faster robot's ceiling

For each suite (its pedestrians must ignore the robot: ``constant``, ``waypoints`` or
``replay`` motion) the frozen worlds are run once per controller (perfect sensors) and
:func:`jaxnav.eval.feasibility.success_ceiling` bounds, from the recorded pedestrian
tracks, the success of every controller whose speed never exceeds the robot's top
speed (and, for a forward-only diff drive such as the burger, whose turns never exceed
its top turn rate; the ``holonomic`` column drops that), knowing the future. The table
gives the bound, how the infeasible episodes are lost (every way collides / out of
time) and each controller's success with a 95% Wilson interval / collisions
(``stand``'s collisions: how often the pedestrians walk into a robot that does
nothing; ``mpc`` / ``mpc-cv``: the privileged planner of :mod:`jaxnav.baselines.mpc`
that knows the discs' future / their current velocities). A controller that wins an
episode the bound calls infeasible is flagged (the bound would be unsound).
``--speeds`` repeats the bound for other top speeds on the same tracks (the
suite's time limit stays the burger's).
The seconds the bound took are printed apart from the rollouts'. ``--pictures DIR``
draws, with the last controller's robot, one episode every controller loses (trapped)
and one the last controller lost that the bound leaves open.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

CONTROLLERS = "stand,straight,orca,dwa,mpc-cv,mpc,turtlebot3-generalist"


def main() -> None:
    import dataclasses

    import numpy as np

    from jaxnav.config import SensorConfig
    from jaxnav.eval.controller import BASELINES, load_controller
    from jaxnav.eval.evaluate import rollout_suite
    from jaxnav.eval.feasibility import NON_REACTIVE, success_ceiling, turn_limit
    from jaxnav.eval.metrics import wilson_interval
    from jaxnav.eval.suites import get_suite, suite_env

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suites", default="stage4,replay")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0, help="0: the frozen worlds the cards use")
    ap.add_argument("--controllers", default=CONTROLLERS, help="baselines or policy names")
    ap.add_argument("--speeds", default="", help="extra top speeds (m/s) for the bound")
    ap.add_argument("--resolution", type=float, default=0.02, help="grid cell (m)")
    ap.add_argument("--window", type=int, default=8, help="longest dilation (steps)")
    ap.add_argument("--pictures", default="", help="folder for two reachable-set pictures")
    args = ap.parse_args()

    names = [c for c in args.controllers.split(",") if c]
    speeds = [float(s) for s in args.speeds.split(",") if s]
    head = ["suite", "bound", "trapped", "too far", "bound s", "holonomic"]
    head += [f"bound @ {s:g} m/s" for s in speeds] + names
    print("| " + " | ".join(head) + " |")
    print("|" + " --- |" * len(head))
    for name in args.suites.split(","):
        suite = get_suite(name)
        cells, trajs, traj0, walls = [], [], None, 0.0
        for c in names:
            loaded = load_controller(**({"baseline": c} if c in BASELINES else {"policy": c}))
            cfg = suite_env(suite, loaded.env)
            if cfg.scenario.pedestrian_motion not in NON_REACTIVE:
                raise SystemExit(
                    f"{name}: pedestrian_motion={cfg.scenario.pedestrian_motion} reacts to "
                    f"the robot; the bound needs one of {', '.join(NON_REACTIVE)}"
                )
            cfg = dataclasses.replace(cfg, sensors=SensorConfig())
            traj, _, wall, _ = rollout_suite(loaded, cfg, suite.keys(args.episodes, args.seed))
            walls += wall
            if traj0 is None:  # the bound reads the first controller's episodes
                traj0, max_w = traj, turn_limit(cfg)
            last = (c, traj)
            trajs.append((c, traj))
            if not np.allclose(traj.ped_pos, traj0.ped_pos, atol=1e-5):
                raise SystemExit(f"{name}: the pedestrian tracks differ between controllers")
            rate = float(np.mean(traj.success))
            lo, hi = wilson_interval(rate, traj.success.size)
            hit = float(np.mean(traj.collision_kind > 0))
            cells.append(f"{rate:.3f} [{lo:.2f}, {hi:.2f}] / {hit:.3f}")
        t = time.perf_counter()
        ceiling = success_ceiling(traj0, args.resolution, args.window, max_w=max_w)
        bound_s = time.perf_counter() - t
        holonomic = success_ceiling(traj0, args.resolution, args.window)
        row = [
            f"{name} ({traj0.success.size})",
            f"**{ceiling.rate:.3f}**",
            f"{np.mean(ceiling.trapped >= 0):.3f}",
            f"{np.mean(ceiling.too_far):.3f}",
            f"{bound_s:.0f}",
            f"{holonomic.rate:.3f}",
        ]
        for v in speeds:
            bound = success_ceiling(traj0, args.resolution, args.window, v, max_w)
            row.append(f"{bound.rate:.3f}")
        print("| " + " | ".join(row + cells) + " |", flush=True)
        # the bound is sound only if no controller wins an episode it calls infeasible
        for c, traj in trajs:
            beyond = int(np.sum(traj.success & ~ceiling.feasible))
            early = int(np.sum(traj.success & ceiling.feasible & (traj.steps < ceiling.arrival)))
            if beyond or early:
                print(
                    f"<!-- UNSOUND: {c} won {beyond} episodes the bound calls infeasible "
                    f"and arrived before the bound's step in {early} -->"
                )
        print(f"<!-- {name}: rollouts {walls:.0f} s, compile included -->", flush=True)
        if args.pictures:
            _pictures(Path(args.pictures), name, *last, ceiling, args)


def _pictures(out: Path, suite: str, controller: str, traj, ceiling, args) -> None:
    """A trapped episode and one ``controller`` lost although the bound leaves it open."""
    import numpy as np

    from jaxnav.eval.feasibility import episode_arrival
    from jaxnav.eval.pictures import plot_reachable

    out.mkdir(parents=True, exist_ok=True)
    trapped = np.flatnonzero(ceiling.trapped[:, 0] >= 0)
    lost = np.flatnonzero(ceiling.feasible[:, 0] & (traj.collision_kind[:, 0] > 0))
    for kind, found in (("trapped", trapped), ("open", lost)):
        if not found.size:
            continue
        e = int(found[0])
        sets: list = []
        episode_arrival(traj, e, 0, args.resolution, args.window, max_w=ceiling.max_w, sets=sets)
        hit = int(traj.steps[e, 0])
        if kind == "trapped":
            end = int(ceiling.trapped[e, 0])
            steps, what = [max(end // 3, 1), max(2 * end // 3, 1), end], "every way collides"
        else:
            end = hit
            steps = [max(hit - 10, 1), max(hit - 5, 1), hit]
            what = f"{controller} collides; some way arrives from step {ceiling.arrival[e, 0]}"
        path = out / f"reachable_{suite}_{kind}_{e}.png"
        title = f"{suite}, episode {e}: {what} (step {end})"
        zoom = 1.0 if kind == "trapped" else None  # a trapped robot barely moves
        print(f"wrote {plot_reachable(traj, e, sets, steps, path, title, zoom)}")


if __name__ == "__main__":
    main()
