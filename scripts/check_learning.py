"""Learning-quality check: train from scratch with a shipped config, then evaluate the
final policy deterministically on held-out worlds.

    python scripts/check_learning.py config=configs/ppo.yaml [eval_worlds=1000] \
        [out=benchmarks/learning.jsonl] [section.key=value ...]

Prints one JSON line (config, overrides, machine, wall time of training, env steps,
held-out success / collision / timeout rates, time to goal, env steps to 90% training
success) and appends it to ``out``.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

from jaxnav.cli import int_option, run_main, split_args


def main(argv: list[str]) -> int:
    opts, overrides = split_args(argv, {"config": "ppo.yaml", "eval_worlds": "1000",
                                        "out": "benchmarks/learning.jsonl"})
    import jax

    import jaxnav
    from jaxnav.algorithms import make_algorithm
    from jaxnav.checkpoint import CheckpointDir
    from jaxnav.evaluate import eval_key, make_evaluate
    from jaxnav.plots import read_metrics
    from jaxnav.runner import run_training

    run_dir = Path(f"runs/check-{Path(opts['config']).stem}-{time.strftime('%Y%m%d-%H%M%S')}")
    cfg = jaxnav.load_config(opts["config"], [*overrides, f"train.run_dir={run_dir}",
                                              "train.progress=false"])
    t0 = time.perf_counter()
    code = run_training(cfg, run_dir)
    wall = time.perf_counter() - t0
    if code != 0:
        return code
    env, params = jaxnav.make_env(cfg.env)
    bare, _ = jaxnav.make_env(cfg.env, wrap=False)
    algo = make_algorithm(cfg, env, params)
    template = jax.tree_util.tree_map(lambda x: x[None], jax.jit(algo.init)(jax.random.PRNGKey(0)))
    _, state, meta = CheckpointDir(run_dir / "checkpoints", 1).restore_latest(template)
    state = jax.tree_util.tree_map(lambda x: x[0], state)
    actor, stats = algo.policy_params(state)
    n = int_option(opts, "eval_worlds")
    # a key stream apart from both training and the periodic evaluations
    evaluate = make_evaluate(bare, params, n, cfg.env.max_steps)
    run = jax.jit(lambda key: evaluate(lambda obs: algo.act(actor, stats, obs), key))
    res = jax.device_get(run(jax.random.fold_in(eval_key(cfg.train.seed), 7)))
    train_rows = [r for r in read_metrics(run_dir) if r["kind"] == "train" and r["success"]]
    to90 = next((r["env_steps"] for r in train_rows if r["success"] >= 0.9), None)
    row = {
        "config": opts["config"], "overrides": overrides, "run_dir": str(run_dir),
        "date": time.strftime("%Y-%m-%d"), "machine": f"{platform.machine()} "
        f"{jax.devices()[0].device_kind} x{len(jax.devices())}", "jax": jax.__version__,
        "train_wall_s": round(wall, 1), "env_steps": meta["env_steps"],
        "held_out_worlds": n, "agents_per_world": cfg.env.num_agents,
        **{k: round(float(v), 4) for k, v in res.items()},
        "env_steps_to_90pct_train_success": to90,
    }
    print(json.dumps(row))
    with open(opts["out"], "a") as f:
        f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    run_main(main)
