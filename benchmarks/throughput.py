"""Simulator throughput: steady-state env-steps/s under jit(lax.scan(vmap(step))).

    python benchmarks/throughput.py --worlds 4096 --agents 1 --beams 64
    python benchmarks/throughput.py --worlds 1024 --agents 8 --beams 64 --json out.json

Compile time (first call) is reported apart from the steady state (median of
``--repeats`` timed calls, each blocked on). ``--stack wrapped`` measures the training
wrapper stack (episode statistics + autoreset) instead of the bare simulator.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import jax
import jax.numpy as jnp

import jaxnav


def build(worlds: int, agents: int, beams: int, stack: str, steps: int, extra: list[str]):
    scenario = "random-obstacles" if agents == 1 else "crossings"
    overrides = [
        f"env.num_agents={agents}",
        f"env.lidar.num_beams={beams}",
        f"env.scenario.name={scenario}",
        *extra,
    ]
    if agents > 1:
        overrides += [
            "env.dynamics=cadrl",
            "env.scenario.arena=[12,12]",
            "env.observation.num_neighbors=4",
        ]
    cfg = jaxnav.load_config("ppo.yaml", overrides)
    env, params = jaxnav.make_env(cfg.env, wrap=(stack == "wrapped"))
    if stack == "bare":  # the bare env never resets itself: keep episodes running
        params = params.replace(max_steps=jnp.int32(1 << 30))
    v_reset = jax.vmap(env.reset, (0, None))
    v_step = jax.vmap(env.step, (0, 0, 0, None))

    @jax.jit
    def init(key):
        return v_reset(jax.random.split(key, worlds), params)

    @jax.jit
    def run(carry, key):
        def body(c, k):
            obs, state = c
            ka, ks = jax.random.split(k)
            act = jax.random.uniform(ka, (worlds, agents, 2), minval=-1.0, maxval=1.0)
            obs, state, rew, *_ = v_step(jax.random.split(ks, worlds), state, act, params)
            return (obs, state), rew.sum()

        carry, rews = jax.lax.scan(body, carry, jax.random.split(key, steps))
        return carry, rews.sum()

    return env, init, run


def measure(worlds, agents, beams, stack="bare", steps=100, repeats=5, extra=()):
    env, init, run = build(worlds, agents, beams, stack, steps, list(extra))
    carry = jax.block_until_ready(init(jax.random.PRNGKey(0)))
    t0 = time.perf_counter()
    carry, r = run(carry, jax.random.PRNGKey(1))
    jax.block_until_ready(r)
    compile_s = time.perf_counter() - t0
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        carry, r = run(carry, jax.random.PRNGKey(2 + i))
        jax.block_until_ready(r)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    sc = env.cfg.scenario
    prims = sc.max_segments + sc.max_circles + agents + sc.max_pedestrians
    return {
        "stack": stack,
        "worlds": worlds,
        "agents": agents,
        "beams": beams,
        "steps": steps,
        "compile_plus_first_s": round(compile_s, 3),
        "median_s": round(med, 4),
        "env_steps_per_s": worlds * steps / med,
        "agent_steps_per_s": worlds * agents * steps / med,
        "ray_primitive_tests_per_s": worlds * agents * steps * beams * prims / med,
        "device": jax.devices()[0].device_kind,
        "jax": jax.__version__,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, nargs="+", default=[4096])
    ap.add_argument("--agents", type=int, nargs="+", default=[1])
    ap.add_argument("--beams", type=int, nargs="+", default=[64])
    ap.add_argument("--stack", choices=["bare", "wrapped"], default="bare")
    ap.add_argument("--steps", type=int, default=100, help="steps per timed call")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("overrides", nargs="*", help="extra config overrides (section.key=value)")
    args = ap.parse_args()
    rows = []
    for w in args.worlds:
        for a in args.agents:
            for b in args.beams:
                row = measure(w, a, b, args.stack, args.steps, args.repeats, args.overrides)
                rows.append(row)
                print(
                    f"{row['stack']:7s} worlds={w:6d} agents={a:3d} beams={b:4d}  "
                    f"compile+first={row['compile_plus_first_s']:7.2f}s  "
                    f"env-steps/s={row['env_steps_per_s']:12,.0f}  "
                    f"agent-steps/s={row['agent_steps_per_s']:12,.0f}  "
                    f"ray-tests/s={row['ray_primitive_tests_per_s']:.3g}",
                    flush=True,
                )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
