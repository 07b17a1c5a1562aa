"""Which open-space rule suits a holonomic policy (RESULTS "Pretrained policies",
round 17).

    python benchmarks/open_space.py                                  # the round-17 sweep
    python benchmarks/open_space.py --specs none,2.0:0.1 --suites crossing-1,crowd-10
    python benchmarks/open_space.py --policy runs/x/policy.npz

It evaluates one policy (default the shipped ``multirobot-anyn``), behind its own
velocity filter and in its own frame, with each open-space setting ``HORIZON:MARGIN``
(s, m; ``none`` for the network everywhere; :mod:`jaxnav.deploy.open_space`) on each
suite, with ``--seed 1`` by default: other worlds than the frozen ones its model card
reports, so that the setting is not chosen on the worlds it is judged on. It prints a
Markdown table of success / collision / 90th-percentile extra time (s) per
robot-episode (perfect sensors, ``env.dynamics=cadrl``) and the seconds each row took,
then the setting chosen by the rule benchmarks/goal_frame.py fixed before its sweep: the
highest mean success; among the settings within one point of it, the lowest mean
90th-percentile extra time. ``python -m jaxnav.export ... open_space=HORIZON:MARGIN``
records the choice.
"""

from __future__ import annotations

import argparse
import dataclasses

SUITES = "crossing-1,crossing-4,crossing-10,circle-20,crowd-10"
SPECS = "none,1.0:0.1,1.5:0.1,2.0:0.1,3.0:0.1,4.0:0.1,2.0:0.3"


def _spec(text: str):
    from jaxnav.deploy.open_space import parse_choice

    return parse_choice("off" if text == "none" else text)


def main() -> None:
    from goal_frame import choose  # benchmarks/, the script's own folder
    from velocity_filter import sweep_rows

    from jaxnav.eval.controller import load_controller

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default="multirobot-anyn")
    p.add_argument("--suites", default=SUITES)
    p.add_argument("--specs", default=SPECS, help="H:M[:DETOUR[:NEAR]] (s, m, deg, m), or none")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    base = load_controller(policy=args.policy)
    variants = {t: dataclasses.replace(base, open_space=_spec(t)) for t in args.specs.split(",")}
    rows = sweep_rows(
        variants, args.suites.split(","), args.episodes, args.seed, "horizon s : margin m"
    )
    print(f"\nchosen: {choose(rows)}")


if __name__ == "__main__":
    main()
