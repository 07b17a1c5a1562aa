"""How long ``python -m jaxnav.eval`` takes for one suite: compile, rollout, A*, metrics.

    python benchmarks/eval_speed.py [policy=RUN_DIR|policy.npz | baseline=straight] \
        [suite=random-obstacles] [episodes=1000] [out=benchmarks/out/eval_speed.json]

Reports each phase apart (compile time separate from the steady-state rollout) and the
total, and appends nothing: it writes one JSON file.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from jaxnav.cli import int_option, run_main, split_args  # noqa: E402


def main(argv: list[str]) -> int:
    opts, rest = split_args(
        argv,
        {
            "policy": "",
            "baseline": "",
            "suite": "random-obstacles",
            "episodes": "1000",
            "out": "benchmarks/out/eval_speed.json",
        },
    )
    import jax
    import numpy as np

    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.evaluate import reference_paths
    from jaxnav.eval.metrics import aggregate, episode_metrics
    from jaxnav.eval.rollout import eval_env, make_rollout, to_trajectories
    from jaxnav.eval.suites import get_suite, suite_env

    t_start = time.perf_counter()
    if not opts["policy"] and not opts["baseline"]:
        opts["baseline"] = "straight"
    loaded = load_controller(policy=opts["policy"], baseline=opts["baseline"])
    suite = get_suite(opts["suite"])
    n = int_option(opts, "episodes")
    cfg = suite_env(suite, loaded.env)
    env, params = eval_env(cfg)
    run = jax.jit(make_rollout(env, params, loaded.make(env.unwrapped), cfg.max_steps))
    keys = suite.keys(n)
    t0 = time.perf_counter()
    compiled = run.lower(keys).compile()
    t1 = time.perf_counter()
    record = jax.block_until_ready(compiled(keys))
    t2 = time.perf_counter()
    record = jax.block_until_ready(compiled(suite.keys(n, seed=1)))  # steady state
    t3 = time.perf_counter()
    traj = to_trajectories(record, cfg.dt, cfg.goal_tolerance)
    t4 = time.perf_counter()
    traj.shortest, _ = reference_paths(traj, cfg)
    t5 = time.perf_counter()
    agg = aggregate(episode_metrics(traj), traj)
    t6 = time.perf_counter()
    steps = n * cfg.max_steps
    row = {
        "controller": loaded.name,
        "suite": suite.name,
        "episodes": n,
        "agents": cfg.num_agents,
        "max_steps": cfg.max_steps,
        "machine": f"{platform.machine()} {jax.devices()[0].device_kind} x{len(jax.devices())}",
        "jax": jax.__version__,
        "load_s": round(t0 - t_start, 2),
        "compile_s": round(t1 - t0, 2),
        "first_rollout_s": round(t2 - t1, 2),
        "steady_rollout_s": round(t3 - t2, 2),
        "steady_world_steps_per_s": round(steps / (t3 - t2)),
        "to_host_s": round(t4 - t3, 2),
        "astar_s": round(t5 - t4, 2),
        "metrics_s": round(t6 - t5, 2),
        # what one suite of python -m jaxnav.eval costs: compile + one rollout + A* + metrics
        "total_s": round((t2 - t_start) + (t6 - t3), 2),
        "success": round(float(agg["success"]["mean"]), 4),
        "astar_known": float(np.isfinite(traj.shortest).mean()),
    }
    print(json.dumps(row, indent=1))
    Path(opts["out"]).parent.mkdir(parents=True, exist_ok=True)
    Path(opts["out"]).write_text(json.dumps(row, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    run_main(main)
