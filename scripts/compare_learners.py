"""Every learner on the same single-robot task, the same env-step budget and 3 seeds,
evaluated on the same held-out worlds: a table (markdown) and a plot.

    python scripts/compare_learners.py [learners=ppo,sac,dqn,td3,ddpg] [steps=300000] \
        [seeds=3] [eval_worlds=1000] [out=benchmarks/out/compare_learners] [reuse=false] \
        [section.key=value ...]

Each learner trains from its shipped config (``<name>.yaml``: sac.yaml's task, DQN on
``discrete11``) with ``train.total_steps=steps`` and ``train.num_seeds=seeds`` (the
seeds vmapped in one run), then every seed's final policy is evaluated
deterministically on ``eval_worlds`` held-out worlds (the same key for every learner).
Writes ``<out>.md`` (the table), ``<out>.json`` (raw rows) and ``<out>.png`` (held-out
success per seed and the rolling training success against env steps).
``reuse=true`` keeps the rows of learners already in ``<out>.json`` (same steps and seeds)
instead of training them again, so the learners can be run one command at a time.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from jaxnav.cli import int_option, run_main, split_args
from jaxnav.config import ConfigError


def steps_to(rows: list[dict], seed: int, level: float, window: int = 200) -> int | None:
    """First env step at which seed ``seed``'s last ``window`` training episodes reach a
    success rate of ``level`` (None if never)."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from check_learning import steps_to_success

    return steps_to_success([r for r in rows if r.get("seed") == seed], level, window)


def evaluate_seeds(run_dir: Path, n: int) -> list[dict]:
    import jax

    from jaxnav.eval.periodic import held_out_env, make_periodic_evaluate
    from jaxnav.eval.rollout import eval_key
    from jaxnav.run_dir import load_run

    cfg, env, algo, state = load_run(run_dir, "latest")
    ev, ev_params = held_out_env(cfg, env.unwrapped)
    evaluate = make_periodic_evaluate(ev, ev_params, n, ev.unwrapped.cfg.max_steps)

    @jax.jit
    def run(one, key):
        actor, stats = algo.policy_params(one)
        return evaluate(lambda obs: algo.act(actor, stats, obs), key)

    key = jax.random.fold_in(eval_key(0), 7)  # the same worlds for every learner and seed
    out = []
    for i in range(cfg.train.num_seeds):
        one = jax.tree_util.tree_map(lambda x, i=i: x[i], state)
        res = jax.device_get(run(one, key))
        out.append({k: float(v) for k, v in res.items()})
    return out


def plot(rows: list[dict], runs: dict[str, Path], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from jaxnav.train_log import read_metrics

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    names = [r["learner"] for r in rows]
    for i, r in enumerate(rows):
        s = np.array(r["success_per_seed"])
        ax1.bar(i, s.mean(), color=f"C{i}", alpha=0.6)
        ax1.plot([i] * len(s), s, "k.", ms=8)
    ax1.set_xticks(range(len(names)), names)
    ax1.set_ylim(min(0.5, min(min(r["success_per_seed"]) for r in rows) - 0.05), 1.0)
    ax1.set_ylabel("held-out success (dots: seeds)")
    for i, (name, run_dir) in enumerate(runs.items()):
        metrics = [m for m in read_metrics(run_dir) if m["kind"] == "train"]
        for seed in sorted({m["seed"] for m in metrics}):
            mine = [
                m for m in metrics if m["seed"] == seed and m.get("rolling/success") is not None
            ]
            ax2.plot(
                [m["env_steps"] for m in mine],
                [m["rolling/success"] for m in mine],
                color=f"C{i}",
                lw=1,
                label=name if seed == min(m["seed"] for m in metrics) else None,
            )
    ax2.set_xlabel("env steps")
    ax2.set_ylabel("training success (rolling)")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(out)


def table(rows: list[dict]) -> str:
    def spread(v):
        import numpy as np

        return f"{np.mean(v):.3f} ± {np.std(v):.3f}"

    lines = [
        "| learner | config | held-out success | collision | timeout | env steps to 90% "
        "(per seed) | train wall (s, all seeds) | env-steps/s (all seeds) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        to90 = ", ".join("-" if s is None else f"{s:,}" for s in r["to90_per_seed"])
        lines.append(
            f"| {r['learner']} | `{r['config']}` | {spread(r['success_per_seed'])} | "
            f"{spread(r['collision_per_seed'])} | {spread(r['timeout_per_seed'])} | {to90} | "
            f"{r['train_wall_s']:.0f} | {r['env_steps_per_s']:,.0f} |"
        )
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    opts, overrides = split_args(
        argv,
        {
            "learners": "ppo,sac,dqn,td3,ddpg",
            "steps": "300000",
            "seeds": "3",
            "eval_worlds": "1000",
            "out": "benchmarks/out/compare_learners",
            "reuse": "false",
        },
    )
    import jaxnav
    from jaxnav.runner import run_training
    from jaxnav.train_log import read_metrics

    steps, seeds = int_option(opts, "steps"), int_option(opts, "seeds")
    out = Path(opts["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    if opts["reuse"] not in ("true", "false"):
        raise ConfigError("reuse", f"expected true or false, got {opts['reuse']!r}")
    done = {}
    if opts["reuse"] == "true" and out.with_suffix(".json").exists():
        for r in json.loads(out.with_suffix(".json").read_text()):
            if r["env_steps"] >= steps and len(r["seeds"]) == seeds:
                done[r["learner"]] = r
    rows, runs = [], {}
    for name in opts["learners"].split(","):
        if name in done:
            rows.append(done[name])
            runs[name] = Path(done[name]["run_dir"])
            continue
        run_dir = Path(f"runs/compare-{name}-{stamp}")
        cfg = jaxnav.load_config(
            f"{name}.yaml",
            [
                f"train.total_steps={steps}",
                f"train.num_seeds={seeds}",
                "train.eval_every=0",
                f"train.checkpoint_every={steps}",
                "train.progress=false",
                f"train.run_dir={run_dir}",
                *overrides,
            ],
        )
        if run_training(cfg, run_dir) != 0:
            return 1
        summary = json.loads((run_dir / "summary.json").read_text())
        res = evaluate_seeds(run_dir, int_option(opts, "eval_worlds"))
        metrics = read_metrics(run_dir)
        seed_ids = [cfg.train.seed + i for i in range(seeds)]
        wall = summary["wall_s_this_session"]
        rows.append(
            {
                "learner": name,
                "config": f"{name}.yaml",
                "run_dir": str(run_dir),
                "env_steps": summary["env_steps"],
                "seeds": seed_ids,
                "success_per_seed": [r["success"] for r in res],
                "collision_per_seed": [r["collision"] for r in res],
                "timeout_per_seed": [r["timeout"] for r in res],
                "to90_per_seed": [steps_to(metrics, s, 0.9) for s in seed_ids],
                "train_wall_s": wall,
                "env_steps_per_s": summary["env_steps"] * seeds / max(wall, 1e-9),
            }
        )
        runs[name] = run_dir
        print(json.dumps(rows[-1]), flush=True)
        kept = [r for n, r in done.items() if n not in runs]  # reused, not asked for now
        out.with_suffix(".json").write_text(json.dumps(rows + kept, indent=1))  # so far
    md = table(rows)
    out.with_suffix(".md").write_text(md + "\n")
    plot(rows, runs, out.with_suffix(".png"))
    print(md)
    return 0


if __name__ == "__main__":
    run_main(main)
