"""How much of the predictive dodge survives a tracker's errors (RESULTS round 21).

    python benchmarks/dodge_noise.py                       # stage4, 200 worlds
    python benchmarks/dodge_noise.py --noise 0:0,0.05:0.1 --episodes 50

The shipped generalist runs behind ``dodge=on`` (:mod:`jaxnav.deploy.dodge`) with the
discs it is fed perturbed each step by independent Gaussian errors of ``POS`` m in
position and ``VEL`` m/s in velocity (per axis), as a tracker's would be; the policy
itself sees what it always sees. Perfect sensors, the suite's frozen worlds; success
[95% Wilson interval] / collisions per noise level, and the wall time apart.
"""

from __future__ import annotations

import argparse
import dataclasses
import time


def main() -> None:
    import jax
    import numpy as np

    from jaxnav.config import SensorConfig
    from jaxnav.deploy.dodge import DodgeSpec
    from jaxnav.eval.controller import dodged, load_controller
    from jaxnav.eval.evaluate import rollout_suite
    from jaxnav.eval.metrics import wilson_interval
    from jaxnav.eval.suites import get_suite, suite_env

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="stage4")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--policy", default="turtlebot3-generalist")
    ap.add_argument("--noise", default="0.05:0.1,0.1:0.3", help="POS:VEL (m, m/s) levels")
    ap.add_argument(
        "--dodge", default="", help="DodgeSpec fields, KEY=VALUE,... (e.g. vel_error=0.1)"
    )
    args = ap.parse_args()
    fields = dict(kv.split("=", 1) for kv in args.dodge.split(",") if kv)
    spec = DodgeSpec.from_dict(fields)
    print(f"dodge: {spec}")

    suite = get_suite(args.suite)
    base = load_controller(policy=args.policy)
    cfg = dataclasses.replace(suite_env(suite, base.env), sensors=SensorConfig())
    print(f"| {args.suite}: track noise (m, m/s) | success [95% CI] / collisions | wall s |")
    print("| --- | ---: | ---: |")
    for level in args.noise.split(","):
        pos_sd, vel_sd = (float(x) for x in level.split(":"))

        def make(env, pos_sd=pos_sd, vel_sd=vel_sd):
            act = dodged(base.make(env), env, spec)

            def noisy(key, obs, state, params):
                k_pos, k_vel = jax.random.split(jax.random.fold_in(key, 7))
                peds = state.peds
                peds = peds.replace(
                    pos=peds.pos + pos_sd * jax.random.normal(k_pos, peds.pos.shape),
                    vel=peds.vel + vel_sd * jax.random.normal(k_vel, peds.vel.shape),
                )
                # the policy reads obs only; the dodge reads the perturbed discs
                return act(key, obs, state.replace(peds=peds), params)

            return noisy

        loaded = dataclasses.replace(base, make=make)
        t = time.perf_counter()
        traj, *_ = rollout_suite(loaded, cfg, suite.keys(args.episodes, 0))
        wall = time.perf_counter() - t
        rate = float(np.mean(traj.success))
        lo, hi = wilson_interval(rate, traj.success.size)
        hit = float(np.mean(traj.collision_kind > 0))
        print(
            f"| {pos_sd:g} : {vel_sd:g} | {rate:.3f} [{lo:.2f}, {hi:.2f}] / {hit:.3f} "
            f"| {wall:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
