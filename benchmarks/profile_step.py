"""Where a step's time goes: the simulator's jitted pieces timed apart.

    python benchmarks/profile_step.py [--worlds 1024] [--matched] [section.key=value ...]

Times, per world, ``generate`` (a fresh world), ``reset`` (world + first scan +
observation), ``scan`` (the lidar pass), ``observe`` and a bare ``step`` under
``jit(vmap(...))`` (median of 7 calls after a warm-up). ``--matched`` uses the
JaxNav-matched work of ``throughput.py --peers`` (200 beams, 11 x 11 m grid, 1 robot).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

import jaxnav


def _per_world_us(fn, args, worlds: int, repeats: int = 7) -> float:
    f = jax.jit(fn)
    jax.block_until_ready(f(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6 / worlds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=1024)
    ap.add_argument("--matched", action="store_true", help="the JaxNav-matched work")
    ap.add_argument("overrides", nargs="*", help="config overrides (section.key=value)")
    args = ap.parse_args()
    extra = list(args.overrides)
    if args.matched:
        sys.path.insert(0, str(Path(__file__).parent))
        from throughput import MATCHED

        extra = ["env.num_agents=1", *MATCHED, *extra]
    cfg = jaxnav.load_config("ppo.yaml", extra)
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    w = args.worlds
    keys = jax.random.split(jax.random.PRNGKey(0), w)
    _, state = jax.jit(jax.vmap(lambda k: env.reset(k, params)))(keys)
    actions = jnp.zeros((w, env.num_agents, env.action_size))
    pieces = {
        "generate": (jax.vmap(lambda k: env.generate(k, params)), (keys,)),
        "reset": (jax.vmap(lambda k: env.reset(k, params)), (keys,)),
        "scan": (jax.vmap(lambda s: env.scan(s.world, s.agents, s.peds, params)), (state,)),
        "observe": (jax.vmap(lambda s: env.observe(s, params)), (state,)),
        "step": (
            jax.vmap(lambda s, a: env.step(jax.random.PRNGKey(0), s, a, params)),
            (state, actions),
        ),
    }
    print(f"{w} worlds, {env.num_agents} robot(s), {env.num_beams} beams, {jax.devices()[0]}")
    for name, (fn, fn_args) in pieces.items():
        print(f"  {name:9s} {_per_world_us(fn, fn_args, w):8.2f} us per world")


if __name__ == "__main__":
    main()
