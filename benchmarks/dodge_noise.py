"""How much of the predictive dodge survives a tracker's errors (RESULTS rounds 21, 22).

    python benchmarks/dodge_noise.py                       # stage4, 200 worlds
    python benchmarks/dodge_noise.py --noise 0:0,0.05:0.1 --episodes 50
    python benchmarks/dodge_noise.py --noise 0.05:0.1 --hold 1 --dodge vel_error=0.05
    python benchmarks/dodge_noise.py --noise 0:0,0.05:0.1 --baseline mpc-cv  # no dodge

The shipped generalist runs behind ``dodge=on`` (:mod:`jaxnav.deploy.dodge`) with the
discs it is fed perturbed each step by independent Gaussian errors of ``POS`` m in
position and ``VEL`` m/s in velocity (per axis), as a tracker's would be; the policy
itself sees what it always sees. The errors are white (drawn afresh each step) or, with
``--hold S``, smooth in time as a filtering tracker's are: drawn every S s and
interpolated linearly between (rescaled so that their SD stays ``POS`` and ``VEL``).
``--baseline NAME`` runs a baseline (``mpc-cv``, ``orca``, ...) on the same perturbed
discs instead, without the dodge, to tell what the information allows from what the
dodge makes of it. Perfect sensors, the suite's frozen worlds; success [95% Wilson
interval] / collisions per noise level, and the wall time apart.
"""

from __future__ import annotations

import argparse
import dataclasses
import time


def smooth_errors(episode_key, step, hold: int, shape: tuple[int, ...]):
    """(2, *shape) standard-normal errors at ``step`` on one smooth path per
    ``episode_key``: independent draws every ``hold`` steps, interpolated linearly between
    and rescaled so that each stays unit-variance (the variance of a linear blend of two
    draws dips to a half midway)."""
    import jax
    import jax.numpy as jnp

    knot, frac = step // hold, (step % hold) / hold

    def at(i):
        return jax.random.normal(jax.random.fold_in(episode_key, i), (2, *shape))

    blend = (1 - frac) * at(knot) + frac * at(knot + 1)
    return blend / jnp.sqrt((1 - frac) ** 2 + frac**2)


def main() -> None:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxnav.config import ConfigError, SensorConfig
    from jaxnav.deploy.dodge import DodgeSpec
    from jaxnav.eval.controller import dodged, load_controller
    from jaxnav.eval.evaluate import rollout_suite
    from jaxnav.eval.metrics import wilson_interval
    from jaxnav.eval.suites import get_suite, suite_env

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default="stage4")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--policy", default="turtlebot3-generalist")
    ap.add_argument("--baseline", default="", help="a baseline instead (no dodge): mpc-cv, ...")
    ap.add_argument("--noise", default="0.05:0.1,0.1:0.3", help="POS:VEL (m, m/s) levels")
    ap.add_argument(
        "--hold", type=float, default=0.0, help="s between independent errors (0: white)"
    )
    ap.add_argument(
        "--dodge", default="", help="DodgeSpec fields, KEY=VALUE,... (e.g. vel_error=0.1)"
    )
    args = ap.parse_args()
    if args.baseline and args.dodge:
        ap.error("--dodge sets the dodge behind --policy; a --baseline runs without it")
    fields = dict(kv.split("=", 1) for kv in args.dodge.split(",") if kv)
    spec = DodgeSpec.from_dict(fields)
    print(
        (f"baseline {args.baseline}" if args.baseline else f"dodge: {spec}")
        + "; track errors: "
        + (f"smooth over {args.hold:g} s" if args.hold else "white")
    )

    suite = get_suite(args.suite)
    try:
        base = load_controller(
            **({"baseline": args.baseline} if args.baseline else {"policy": args.policy})
        )
    except ConfigError as e:
        ap.error(str(e))
    cfg = dataclasses.replace(suite_env(suite, base.env), sensors=SensorConfig())
    hold = max(round(args.hold / cfg.dt), 1) if args.hold else 0  # steps between knots

    def unit_errors(key, state, shape):
        """(pos, vel) standard-normal errors of this step, each of ``shape``."""
        if not hold:
            k_pos, k_vel = jax.random.split(jax.random.fold_in(key, 7))
            return jax.random.normal(k_pos, shape), jax.random.normal(k_vel, shape)
        # the same episode must see one smooth error path: key it on something fixed for
        # the episode (its robot's goal), not on the rollout's per-step key
        ep = jax.random.PRNGKey(7)
        for bits in jax.lax.bitcast_convert_type(state.agents.goal[0], jnp.uint32):
            ep = jax.random.fold_in(ep, bits)
        both = smooth_errors(ep, state.time, hold, shape)
        return both[0], both[1]

    print(f"| {args.suite}: track noise (m, m/s) | success [95% CI] / collisions | wall s |")
    print("| --- | ---: | ---: |")
    for level in args.noise.split(","):
        pos_sd, vel_sd = (float(x) for x in level.split(":"))

        def make(env, pos_sd=pos_sd, vel_sd=vel_sd):
            act = base.make(env) if args.baseline else dodged(base.make(env), env, spec)

            def noisy(key, obs, state, params):
                peds = state.peds
                e_pos, e_vel = unit_errors(key, state, peds.pos.shape)
                peds = peds.replace(pos=peds.pos + pos_sd * e_pos, vel=peds.vel + vel_sd * e_vel)
                # the policy reads obs only; the dodge (or a baseline) the perturbed discs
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
