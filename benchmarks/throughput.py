"""Simulator throughput: steady-state env-steps/s under jit(lax.scan(vmap(step))).

    python benchmarks/throughput.py --worlds 4096 --agents 1 --beams 64
    python benchmarks/throughput.py --worlds 256 1024 4096 16384 --plot scaling.png
    python benchmarks/throughput.py --worlds 4096 --numpy          # vs plain NumPy
    python benchmarks/throughput.py --peers --worlds 1024          # vs JaxMARL's JaxNav
    python benchmarks/throughput.py --devices 1 2 4 --worlds 1024  # scaling over devices

Compile time (lower + compile) is reported apart from the steady state (median of
``--repeats`` timed calls, each blocked on). ``--stack wrapped`` measures the training
wrapper stack (episode statistics + autoreset) instead of the bare simulator. Memory is
XLA's own account of the compiled call (arguments + outputs + temporaries).

``--devices N ...`` measures weak scaling over a device mesh (:mod:`jaxnav.distributed`):
for each N, the simulator with ``--worlds`` worlds *per device* sharded over N devices,
and training chunks of ppo.yaml and sac.yaml with their worlds (and SAC's batch and
replay) multiplied by N; the efficiency is (steps/s / N) / (steps/s on one device). On a
CPU, force host devices first: XLA_FLAGS=--xla_force_host_platform_device_count=4.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

import jaxnav
from jaxnav.wrappers.batched import batched_step

# JaxNav's matched work: 200 beams over 360 degrees, 6 m, an 11 x 11 m walled room
# with 30% of its 1 m cells filled: for us 36 solid boxes (the grid default) inside the
# 4 walls, and, as a second row, each filled cell's 4 edges as wall segments
MATCHED = [
    "env.lidar.num_beams=200",
    "env.lidar.max_range=6.0",
    "env.scenario.name=grid",
    "env.scenario.arena=[11,11]",
    "env.scenario.grid_fill=0.3",
    "env.scenario.max_segments=4",
    "env.scenario.max_boxes=36",
    "env.scenario.max_circles=0",
    "env.scenario.num_circles=[0,0]",
    "env.scenario.num_walls=[0,0]",
    "env.dynamics=unicycle",
    "env.robot.radius=0.3",
    "env.max_steps=500",
]
MATCHED_SEGMENTS = [
    *MATCHED,
    "env.scenario.grid_primitive=segments",
    "env.scenario.max_segments=148",
]


def build(worlds: int, agents: int, beams: int, stack: str, steps: int, extra: list[str]):
    overrides = [f"env.num_agents={agents}", f"env.lidar.num_beams={beams}"]
    if agents > 1 and "env.scenario.name=grid" not in extra:
        overrides += [
            "env.scenario.name=crossings",
            "env.dynamics=cadrl",
            "env.scenario.arena=[12,12]",
            "env.observation.num_neighbors=4",
        ]
    overrides += extra
    cfg = jaxnav.load_config("ppo.yaml", overrides)
    env, params = jaxnav.make_env(cfg.env, wrap=(stack == "wrapped"))
    if stack == "bare":  # the bare env never resets itself: keep episodes running
        params = params.replace(max_steps=jnp.int32(1 << 30))
    v_reset = jax.vmap(env.reset, (0, None))
    # the trainers' batched step: the wrapped stack resets only the worlds that finished
    v_step = batched_step(env)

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


def _compile(fn, *args):
    """(compiled function, compile seconds, XLA's memory account in bytes or None)."""
    t0 = time.perf_counter()
    compiled = fn.lower(*args).compile()
    seconds = time.perf_counter() - t0
    try:
        m = compiled.memory_analysis()
        memory = int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes)
    except Exception:  # not every backend reports it
        memory = None
    return compiled, seconds, memory


def _time(run, carry, repeats):
    """(compile seconds, median steady-state seconds, memory bytes, carry)."""
    compiled, compile_s, memory = _compile(run, carry, jax.random.PRNGKey(1))
    carry, r = compiled(carry, jax.random.PRNGKey(1))  # the first call: warm-up
    jax.block_until_ready(r)
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        carry, r = compiled(carry, jax.random.PRNGKey(2 + i))
        jax.block_until_ready(r)
        times.append(time.perf_counter() - t0)
    return compile_s, statistics.median(times), memory, carry


def measure(worlds, agents, beams, stack="bare", steps=100, repeats=5, extra=()):
    env, init, run = build(worlds, agents, beams, stack, steps, list(extra))
    carry = jax.block_until_ready(init(jax.random.PRNGKey(0)))
    compile_s, med, memory, carry = _time(run, carry, repeats)
    sc = env.cfg.scenario
    prims = sc.max_segments + sc.max_circles + sc.max_boxes + agents + sc.max_pedestrians
    return {
        "stack": stack,
        "worlds": worlds,
        "agents": agents,
        "beams": beams,
        "steps": steps,
        "compile_s": round(compile_s, 3),
        "median_s": round(med, 4),
        "env_steps_per_s": worlds * steps / med,
        "agent_steps_per_s": worlds * agents * steps / med,
        "ray_primitive_tests_per_s": worlds * agents * steps * beams * prims / med,
        "memory_bytes": memory,
        "device": jax.devices()[0].device_kind,
        "jax": jax.__version__,
    }


def measure_numpy(worlds, agents, beams, steps=5, extra=()):
    """The plain-NumPy step on the same worlds (checked against JAX first)."""
    sys.path.insert(0, str(Path(__file__).parent))
    import numpy as np
    from numpy_sim import NumpySim, check_against_jax

    from jaxnav.sim.raycast import beam_offsets

    overrides = [f"env.num_agents={agents}", f"env.lidar.num_beams={beams}", *extra]
    cfg = jaxnav.load_config("ppo.yaml", overrides)
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    params = params.replace(max_steps=jnp.int32(1 << 30))
    err = check_against_jax(env, params, worlds=8, steps=3)
    keys = jax.random.split(jax.random.PRNGKey(0), worlds)
    _, state = jax.vmap(env.reset, (0, None))(keys, params)
    sim = NumpySim(jax.device_get(state), params, beam_offsets(beams, params.lidar.fov))
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, worlds, agents, 2)).astype(np.float32)
    sim.step(acts[0])  # warm-up
    t0 = time.perf_counter()
    for a in acts:
        sim.step(a)
    dt = (time.perf_counter() - t0) / steps
    return {
        "impl": "numpy",
        "worlds": worlds,
        "agents": agents,
        "beams": beams,
        "env_steps_per_s": worlds / dt,
        "agent_steps_per_s": worlds * agents / dt,
        "max_range_error_vs_jax_m": err,
    }


def measure_jaxnav(worlds, agents, steps=50, repeats=3):
    """JaxMARL's JaxNav at the matched work (random actions, its own autoreset)."""
    from jaxmarl.environments.jaxnav.jaxnav_env import JaxNav

    env = JaxNav(num_agents=agents, lidar_num_beams=200, lidar_max_range=6.0)
    names = env.agents

    @jax.jit
    def init(key):
        return jax.vmap(env.reset)(jax.random.split(key, worlds))

    @jax.jit
    def run(carry, key):
        def body(c, k):
            obs, state = c
            ka, ks = jax.random.split(k)
            act = jax.random.uniform(ka, (agents, worlds, 2), minval=-1.0, maxval=1.0)
            obs, state, rew, dones, _ = jax.vmap(env.step)(
                jax.random.split(ks, worlds), state, {a: act[i] for i, a in enumerate(names)}
            )
            return (obs, state), sum(rew[a].sum() for a in names)

        carry, r = jax.lax.scan(body, carry, jax.random.split(key, steps))
        return carry, r.sum()

    carry = jax.block_until_ready(init(jax.random.PRNGKey(0)))
    first, med, _, _ = _time(run, carry, repeats)
    return {
        "impl": "jaxmarl.JaxNav",
        "worlds": worlds,
        "agents": agents,
        "beams": 200,
        "steps": steps,
        "compile_s": round(first, 3),
        "median_s": round(med, 4),
        "env_steps_per_s": worlds * steps / med,
        "agent_steps_per_s": worlds * agents * steps / med,
    }


def measure_training(algo: str, repeats=3, extra=(), devices: int | None = None):
    """Training throughput of a shipped config: env-steps/s of the jitted chunk (rollout
    and updates together), compile time apart. With ``devices`` the worlds are sharded
    over that many devices as ``python -m jaxnav.train train.devices=N`` does."""
    from jaxnav.algorithms import make_algorithm

    cfg = jaxnav.load_config(f"{algo}.yaml", list(extra))
    env, params = jaxnav.make_env(cfg.env)
    learner = make_algorithm(cfg, env, params)
    if devices is None:
        state = jax.jit(learner.init)(jax.random.PRNGKey(0))
        chunk = jax.jit(learner.chunk, donate_argnums=0)
    else:
        from jaxnav import distributed
        from jaxnav.runner import over_seeds

        topo = distributed.make_topology(str(devices))
        distributed.check_divisible(cfg, learner, devices)
        learner = topo.adapt(learner)
        width = learner.num_worlds * learner.num_agents

        def init():  # one seed, its leading axis kept as the host loop keeps it
            state = over_seeds(learner.init, 1)(jax.random.PRNGKey(0)[None])
            return topo.shard_state(state, width)

        sh = topo.shardings(jax.eval_shape(init))
        state = jax.jit(init, out_shardings=sh)()
        chunk = jax.jit(
            over_seeds(learner.chunk, 1),
            in_shardings=(sh,),
            out_shardings=(sh, topo.replicated),
            donate_argnums=0,
        )
    t0 = time.perf_counter()
    compiled = chunk.lower(state).compile()
    compile_s = time.perf_counter() - t0
    state, m = compiled(state)  # warm-up (and past SAC's random-action warm-up)
    jax.block_until_ready(m)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        state, m = compiled(state)
        jax.block_until_ready(m)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    steps = learner.steps_per_update * cfg.train.updates_per_chunk
    return {
        "impl": f"train-{algo}",
        "devices": devices or 1,
        "worlds": cfg.env.num_worlds,
        "agents": env.num_agents,
        "beams": env.num_beams,
        "compile_s": round(compile_s, 3),
        "median_s": round(med, 4),
        "env_steps_per_s": steps / med,
        "agent_steps_per_s": steps * env.num_agents / med,
        "device": jax.devices()[0].device_kind,
        "jax": jax.__version__,
    }


def measure_sharded_sim(worlds, devices, agents, beams, steps=100, repeats=5, extra=()):
    """The bare simulator with ``worlds`` worlds per device sharded over ``devices``."""
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    from jaxnav import distributed

    topo = distributed.make_topology(str(devices))
    total = worlds * devices
    env, init, run = build(total, agents, beams, "bare", steps, list(extra))
    carry = init(jax.random.PRNGKey(0))
    rep = topo.replicated
    # every world's leaf split over the devices (zero-size padding replicated)
    sh = jax.tree_util.tree_map(
        lambda x: NamedSharding(topo.mesh, P(distributed.AXIS)) if x.size else rep, carry
    )
    carry = jax.device_put(carry, sh)
    run = jax.jit(run, in_shardings=(sh, rep), out_shardings=(sh, rep))
    compile_s, med, _, _ = _time(run, carry, repeats)
    return {
        "impl": "sim",
        "devices": devices,
        "worlds": total,
        "agents": agents,
        "beams": beams,
        "compile_s": round(compile_s, 3),
        "median_s": round(med, 4),
        "env_steps_per_s": total * steps / med,
        "agent_steps_per_s": total * agents * steps / med,
        "device": jax.devices()[0].device_kind,
        "jax": jax.__version__,
    }


def scaled_overrides(algo: str, devices: int) -> list[str]:
    """Weak scaling of a shipped config: N times the worlds (and SAC's minibatch and
    replay, the replay a whole number of world steps)."""
    cfg = jaxnav.load_config(f"{algo}.yaml")
    w = cfg.env.num_worlds * devices
    out = [f"env.num_worlds={w}"]
    if algo == "sac":
        m = w * cfg.env.num_agents
        buffer = -(-cfg.sac.buffer_size * devices // m) * m
        out += [f"sac.batch_size={cfg.sac.batch_size * devices}", f"sac.buffer_size={buffer}"]
    return out


def scaling(devices: list[int], worlds: int, steps: int, repeats: int, extra, algos) -> list:
    """Rows of every benchmark at every device count, with ``efficiency``."""
    rows = []
    for n in devices:
        if n > len(jax.devices()):
            print(f"note: {n} devices asked, {len(jax.devices())} visible; skipping {n}")
            continue
        rows.append(measure_sharded_sim(worlds, n, 1, 64, steps, repeats, extra))
        _print(rows[-1])
        for algo in algos:
            ov = [*scaled_overrides(algo, n), *extra]
            rows.append(measure_training(algo, max(repeats // 2, 1), ov, devices=n))
            _print(rows[-1])
    base = {r["impl"]: r["env_steps_per_s"] for r in rows if r["devices"] == 1}
    for r in rows:
        if r["impl"] in base:
            r["efficiency"] = r["env_steps_per_s"] / r["devices"] / base[r["impl"]]
    print("\nscaling efficiency (steps/s per device against one device):")
    for r in rows:
        eff = f"{r['efficiency']:6.2f}" if "efficiency" in r else "   n/a"
        print(
            f"  {r['impl']:10s} devices={r['devices']:2d} worlds={r['worlds']:7d} "
            f"steps/s={r['env_steps_per_s']:13,.0f}  "
            f"per device={r['env_steps_per_s'] / r['devices']:13,.0f}  efficiency={eff}"
        )
    return rows


def _print(row):
    extra = ""
    if "ray_primitive_tests_per_s" in row:
        mem = row.get("memory_bytes")
        extra = f"  ray-tests/s={row['ray_primitive_tests_per_s']:.3g}" + (
            f"  mem={mem / 2**20:,.0f} MiB" if mem else ""
        )
    first = ""
    if "compile_s" in row:
        first = f"  compile={row['compile_s']:6.2f}s"
    print(
        f"{row.get('impl', 'jaxnav'):15s} {row.get('stack', ''):7s} worlds={row['worlds']:6d} "
        f"agents={row['agents']:3d} beams={row['beams']:4d}{first}  "
        f"env-steps/s={row['env_steps_per_s']:13,.0f}  "
        f"agent-steps/s={row['agent_steps_per_s']:13,.0f}{extra}",
        flush=True,
    )


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    series = {}
    for r in rows:
        if r.get("impl", "jaxnav") == "jaxnav":
            series.setdefault((r["agents"], r["beams"]), []).append(
                (r["worlds"], r["agent_steps_per_s"])
            )
    for (a, b), pts in sorted(series.items()):
        pts.sort()
        ax.plot(*zip(*pts), "o-", label=f"{a} agent(s), {b} beams")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("parallel worlds")
    ax.set_ylabel("agent-steps/s")
    ax.set_title(f"jaxnav simulator on {rows[0]['device']}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, nargs="+", default=[4096])
    ap.add_argument("--agents", type=int, nargs="+", default=[1])
    ap.add_argument("--beams", type=int, nargs="+", default=[64])
    ap.add_argument("--stack", choices=["bare", "wrapped"], default="bare")
    ap.add_argument("--steps", type=int, default=100, help="steps per timed call")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--numpy", action="store_true", help="also time the NumPy implementation")
    ap.add_argument(
        "--peers",
        action="store_true",
        help="JaxMARL JaxNav vs us at matched work, 1 and 4 robots (needs [peers])",
    )
    ap.add_argument(
        "--train",
        nargs="*",
        choices=["ppo", "sac"],
        help="time training chunks of the shipped ppo.yaml / sac.yaml instead",
    )
    ap.add_argument(
        "--devices",
        type=int,
        nargs="+",
        help="weak scaling over 1..N devices: simulator (--worlds per device) and training",
    )
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--plot", help="write a steps/s vs worlds plot to this PNG")
    ap.add_argument("overrides", nargs="*", help="extra config overrides (section.key=value)")
    args = ap.parse_args()
    rows = []
    if args.devices:
        algos = args.train if args.train is not None else ["ppo", "sac"]
        rows = scaling(
            args.devices, args.worlds[0], args.steps, args.repeats, args.overrides, algos
        )
        if args.json:
            with open(args.json, "w") as f:
                json.dump(rows, f, indent=2)
        return
    for algo in args.train or []:
        row = measure_training(algo, args.repeats, args.overrides)
        rows.append(row)
        _print(row)
    if args.train:
        args.worlds = []
    if args.peers:
        try:
            import jaxmarl  # noqa: F401
        except ImportError:
            print("note: jaxmarl is not installed (pip install 'jaxnav[peers]'); skipping peers")
            args.peers = False
    for w in args.worlds:
        if args.peers:
            for a in (1, 4):
                theirs = measure_jaxnav(w, a, args.steps, args.repeats)
                _print(theirs)
                theirs["matched"] = "jaxnav-grid-11x11-200beams"
                rows.append(theirs)
                for shape, matched in (("boxes", MATCHED), ("segments", MATCHED_SEGMENTS)):
                    ours = measure(
                        w, a, 200, "wrapped", args.steps, args.repeats, [*matched, *args.overrides]
                    )
                    _print(ours)
                    ratio = ours["agent_steps_per_s"] / theirs["agent_steps_per_s"]
                    print(
                        f"  -> {ratio:.1f}x JaxNav's agent-steps/s ({a} robot(s), {w} worlds, "
                        f"cells as {shape})"
                    )
                    ours.update(matched="jaxnav-grid-11x11-200beams", cells_as=shape)
                    rows.append(dict(ours, ratio_ours_over_theirs=ratio))
            continue
        for a in args.agents:
            for b in args.beams:
                row = measure(w, a, b, args.stack, args.steps, args.repeats, args.overrides)
                rows.append(row)
                _print(row)
                if args.numpy:
                    npr = measure_numpy(w, a, b, extra=args.overrides)
                    npr["ratio_jax_over_numpy"] = row["env_steps_per_s"] / npr["env_steps_per_s"]
                    rows.append(npr)
                    _print(npr)
                    print(
                        f"  -> {npr['ratio_jax_over_numpy']:.1f}x the NumPy step "
                        f"(ranges agree within {npr['max_range_error_vs_jax_m']:.1e} m)"
                    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    if args.plot:
        plot(rows, args.plot)


if __name__ == "__main__":
    main()
