"""Learning-quality check: train from scratch with a shipped config (or take a finished
run), then evaluate its final (or best) policy deterministically on held-out worlds.

    python scripts/check_learning.py config=configs/sac.yaml [eval_worlds=1000] \
        [out=benchmarks/learning.jsonl] [section.key=value ...]
    python scripts/check_learning.py run_dir=runs/check-sac-... [checkpoint=best]  # a finished run
    python scripts/check_learning.py run_dir=RUN "train.eval_env={scenario: {name: stage3}}"

Prints one JSON line (config, overrides, machine, training wall time, env steps,
held-out success / collision / timeout rates, time to goal, env steps to 90% training
success) and appends it to ``out``.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

from jaxnav.cli import int_option, run_main, split_args


def steps_to_success(rows: list[dict], level: float, window: int = 200) -> int | None:
    """First env step at which the success rate of the last ``window`` finished training
    episodes reaches ``level`` (None if never)."""
    from jaxnav.train_log import RollingEpisodes

    recent = RollingEpisodes(window)
    for r in rows:
        if r["kind"] != "train" or not r["episodes"]:
            continue
        rate = recent.add(r)["rolling/success"]
        if recent.episodes >= window and rate >= level:
            return r["env_steps"]
    return None


def main(argv: list[str]) -> int:
    opts, overrides = split_args(
        argv,
        {
            "config": "sac.yaml",
            "eval_worlds": "1000",
            "out": "benchmarks/learning.jsonl",
            "run_dir": "",
            "checkpoint": "latest",
        },
    )
    import jax

    import jaxnav
    from jaxnav.eval.periodic import held_out_env, make_periodic_evaluate
    from jaxnav.eval.rollout import eval_key
    from jaxnav.run_dir import load_run
    from jaxnav.runner import run_training
    from jaxnav.train_log import read_metrics

    if opts["run_dir"]:
        run_dir = Path(opts["run_dir"])
    else:
        run_dir = Path(f"runs/check-{Path(opts['config']).stem}-{time.strftime('%Y%m%d-%H%M%S')}")
        cfg = jaxnav.load_config(
            opts["config"], [*overrides, f"train.run_dir={run_dir}", "train.progress=false"]
        )
        code = run_training(cfg, run_dir)
        if code != 0:
            return code
    summary = json.loads((run_dir / "summary.json").read_text())
    cfg, env, algo, state = load_run(run_dir, opts["checkpoint"])
    if opts["run_dir"] and overrides:  # e.g. train.eval_env: evaluate it in other worlds
        cfg = jaxnav.load_config(run_dir / "config.yaml", overrides)
    state = jax.tree_util.tree_map(lambda x: x[0], state)  # seed 0
    actor, stats = algo.policy_params(state)
    n = int_option(opts, "eval_worlds")
    # the configured wrapper stack (sensor noise, latency, shield) in held-out worlds
    ev, ev_params = held_out_env(cfg, env.unwrapped)
    bare = ev.unwrapped
    evaluate = make_periodic_evaluate(ev, ev_params, n, bare.cfg.max_steps)
    # a key stream apart from both training and the periodic evaluations
    run = jax.jit(lambda key: evaluate(lambda obs: algo.act(actor, stats, obs), key))
    res = jax.device_get(run(jax.random.fold_in(eval_key(cfg.train.seed), 7)))
    to90 = steps_to_success(read_metrics(run_dir), 0.9)
    row = {
        "config": opts["config"] if not opts["run_dir"] else str(run_dir / "config.yaml"),
        "overrides": overrides,
        "run_dir": str(run_dir),
        "checkpoint": opts["checkpoint"],
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()} {jax.devices()[0].device_kind} x{len(jax.devices())}",
        "jax": jax.__version__,
        "train_wall_s": summary["wall_s_this_session"],
        "env_steps": summary["env_steps"],
        "held_out_worlds": n,
        "agents_per_world": bare.num_agents,
        "eval_scenario": bare.cfg.scenario.name,
        **{k: round(float(v), 4) for k, v in res.items()},
        "env_steps_to_90pct_train_success": to90,
    }
    print(json.dumps(row))
    with open(opts["out"], "a") as f:
        f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    run_main(main)
