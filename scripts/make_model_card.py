"""Ship a trained policy: copy its export into ``jaxnav/policies/NAME/`` and write the
model card from the evaluations (``MODEL_CARD.md`` for people, ``card.json`` for CI).

    python scripts/make_model_card.py name=turtlebot3-generalist run=runs/pre/X \\
        eval=OUT/suites robust=OUT/robust check=random-obstacles:48,stage3:24 \\
        notes=NOTES.md picture=OUT/suites/traj_X_stage4.png [file=policy|policy_best] \\
        wall_s=SECONDS [dest=DIR] [commit=REV] [command="..."] [title="..."] [env_steps=N]

``eval`` and ``robust`` are ``python -m jaxnav.eval`` output folders (``eval.json``;
the first controller of ``eval`` is the policy, others such as ``baseline=orca`` are
put side by side); ``check`` the short evaluations CI repeats (suite:episodes, perfect
sensors, see :mod:`jaxnav.policies.check`); ``notes`` a Markdown file with the known
failure modes (written by a person who looked at the pictures); ``picture`` a PNG, or
``auto`` for the trajectories of the suite it fails most, shipped as ``failures.png``;
``wall_s`` the training's wall-clock time (the trainer's last line); ``dest`` where the
card goes (default: the shipped folder, ``jaxnav/policies/NAME``); ``commit`` the code
the policy trained on (default: the checkout writing the card); ``command`` how it was
trained (default: ``bash scripts/train_pretrained.sh``); ``env_steps`` the training's
length (default: the last train row of the run's ``metrics.jsonl``; give it when ``run``
is a copy of a shipped export without its training log).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
from pathlib import Path

from jaxnav.cli import run_main, split_args
from jaxnav.config import ConfigError

SHIPPED = ("policy.npz", "policy.json", "config.yaml", "failures.png")
NETWORK = ("hidden", "activation", "lidar_encoder", "neighbors", "neighbor_hidden", "policy")


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _num(v) -> str:
    """A robot limit for people: 0.2000000029 -> 0.2, ranges as lo-hi."""
    if isinstance(v, (list, tuple)):
        return "-".join(f"{x:.3g}" for x in v) if v[0] != v[1] else f"{v[0]:.3g}"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def suite_rows(results: list[dict]) -> list[str]:
    """Markdown rows: suite, episodes x agents, success, collision, timeout, extra time,
    path / A*, sharp turns, velocity fluctuation, field acceptance."""
    head = (
        "| suite | episodes x robots | success [95% CI] | collision | timeout | "
        "extra time (s) | path / A* | sharp turns / 10 m | velocity fluctuation | "
        "field acceptance |"
    )
    from jaxnav.eval.pictures import _cell  # "mean [lo, hi]", as the eval report writes it

    rows = [head, "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for r in results:
        a = r["aggregate"]
        fa = r.get("field_acceptance", {})
        verdicts = [v.get("pass") for v in fa.values() if v.get("pass") is not None]
        field = "n/a" if not verdicts else ("pass" if all(verdicts) else "**fail**")
        rows.append(
            f"| {r['suite']} | {r['episodes']} x {r['agents']} | {_cell(a.get('success'), 3)} | "
            f"{_cell(a.get('collision'), 3)} | {_cell(a.get('timeout'), 3)} | "
            f"{_cell(a.get('extra_time'), 1)} | {_cell(a.get('path_ratio_astar'), 3)} | "
            f"{_cell(a.get('sharp_turns_per_10m'), 2)} | "
            f"{_cell(a.get('velocity_fluctuation'), 3)} | {field} |"
        )
    return rows


def p90_extra_time(r: dict) -> float:
    """90th percentile of the extra time (s) of the robot-episodes that arrived."""
    import numpy as np

    x = np.asarray(r["per_episode"]["extra_time"], dtype=float).ravel()
    x = x[np.isfinite(x)]
    return float(np.percentile(x, 90)) if x.size else float("nan")


def _outcome(r: dict) -> str:
    s = r["aggregate"]["success"]["mean"]
    return f"{s:.3f} / {1 - s:.3f} / {p90_extra_time(r):.1f}"


def baseline_rows(results: list[dict], others: list[dict]) -> list[str]:
    names = list(dict.fromkeys(r["controller"] for r in others))
    rows = [
        f"| suite | {results[0]['controller']} | " + " | ".join(names) + " |",
        "| --- | ---: |" + " ---: |" * len(names),
    ]
    for r in results:
        cells = [
            next(
                (_outcome(o) for o in others if o["controller"] == n and o["suite"] == r["suite"]),
                "",
            )
            for n in names
        ]
        rows.append(f"| {r['suite']} | {_outcome(r)} | " + " | ".join(cells) + " |")
    return rows


def robustness_rows(results: list[dict]) -> list[str]:
    from jaxnav.eval.report import robustness_cell

    robust = [r for r in results if r.get("robustness")]
    if not robust:
        return []
    names = list(robust[0]["robustness"])
    rows = ["| suite | " + " | ".join(names) + " |", "| --- |" + " ---: |" * len(names)]
    for r in robust:
        cells = [robustness_cell(n, r["robustness"][n]) for n in names]
        rows.append(f"| {r['suite']} | " + " | ".join(cells) + " |")
    return rows


def _summary(results: list[dict]) -> dict:
    return {
        r["suite"]: {
            "episodes": r["episodes"],
            "agents": r["agents"],
            **{
                k: {kk: r["aggregate"][k].get(kk) for kk in ("mean", "ci_low", "ci_high")}
                for k in ("success", "collision", "timeout")
                if k in r["aggregate"]
            },
            **(
                {
                    "robustness": {
                        n: {"success": v["success"], "delta": v["delta"]}
                        for n, v in r["robustness"].items()
                    }
                }
                if r.get("robustness")
                else {}
            ),
        }
        for r in results
    }


def _env_steps(run: Path) -> int:
    from jaxnav.train_log import read_metrics

    rows = [r for r in read_metrics(run) if r.get("kind") == "train"]
    return int(rows[-1]["env_steps"]) if rows else 0


def main(argv: list[str]) -> int:
    opts, rest = split_args(
        argv,
        {
            "name": "",
            "run": "",
            "file": "policy",
            "eval": "",
            "robust": "",
            "check": "",
            "notes": "",
            "picture": "",
            "command": "bash scripts/train_pretrained.sh",
            "title": "",
            "wall_s": "",
            "dest": "",
            "commit": "",
            "env_steps": "",
        },
    )
    if rest:
        raise ConfigError(rest[0].split("=")[0], "unknown option")
    for k in ("name", "run", "eval", "check", "wall_s"):
        if not opts[k]:
            raise ConfigError(k, f"give {k}=...")
    try:
        wall_s = float(opts["wall_s"])
    except ValueError:
        raise ConfigError("wall_s", f"expected seconds, got {opts['wall_s']!r}") from None
    if opts["env_steps"] and not opts["env_steps"].isdigit():
        raise ConfigError("env_steps", f"expected a whole number, got {opts['env_steps']!r}")
    from jaxnav import policies
    from jaxnav.policies.check import short_check

    run = Path(opts["run"])
    dest = Path(opts["dest"]) if opts["dest"] else policies.POLICIES_DIR / opts["name"]
    dest.mkdir(parents=True, exist_ok=True)
    for suffix in (".npz", ".json"):
        shutil.copyfile(run / f"{opts['file']}{suffix}", dest / f"policy{suffix}")
    shutil.copyfile(run / "config.yaml", dest / "config.yaml")
    suites = json.loads((Path(opts["eval"]) / "eval.json").read_text())
    robust = json.loads((Path(opts["robust"]) / "eval.json").read_text()) if opts["robust"] else {}
    mine = suites["controllers"][0]["name"]  # the policy; any others are baselines
    results = [r for r in suites["results"] if r["controller"] == mine]
    others = [r for r in suites["results"] if r["controller"] != mine]
    picture = opts["picture"]
    if picture == "auto":  # the trajectories of the suite it fails most
        from jaxnav.eval.cli import _slug

        worst = min(results, key=lambda r: r["aggregate"]["success"]["mean"])
        picture = str(Path(opts["eval"]) / f"traj_{_slug(mine)}_{_slug(worst['suite'])}.png")
    (dest / "failures.png").unlink(missing_ok=True)  # never a stale one from a previous card
    if picture:  # a 256-colour palette: a quarter of the size, the same plot
        from PIL import Image

        with Image.open(picture) as im:
            im.convert("RGB").quantize(256).save(dest / "failures.png", optimize=True)
    checks = []
    for item in opts["check"].split(","):
        suite, episodes = item.split(":")
        checks.append(short_check(dest / "policy.npz", suite, int(episodes)))
        print(json.dumps(checks[-1]), flush=True)
    commit = (
        opts["commit"]
        or subprocess.run(  # default: the commit writing the card
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
    )
    training = {
        "env_steps": int(opts["env_steps"]) if opts["env_steps"] else _env_steps(run),
        "wall_s": wall_s,
        "command": opts["command"],
        "config": "config.yaml (beside this card; the run's resolved config)",
        "commit": commit,
        "machine": f"{platform.machine()} CPU, {os.cpu_count()} cores",
        "exported": opts["file"],
    }
    card = {
        "name": opts["name"],
        "training": training,
        "evaluation": {
            "command": suites.get("command"),
            "robustness_command": robust.get("command"),
            "suites": _summary(results),
            "robustness": _summary(robust.get("results", [])),
        },
        "check": checks,
        "sha256": {f: sha256(dest / f) for f in SHIPPED if (dest / f).exists()},
    }
    (dest / "card.json").write_text(json.dumps(card, indent=1) + "\n")

    meta = json.loads((dest / "policy.json").read_text())
    notes = Path(opts["notes"]).read_text().strip() if opts["notes"] else "(none written)"
    minutes = training["wall_s"] / 60
    md = [
        f"# {opts['title'] or opts['name']}",
        "",
        f'`jaxnav.deploy.load_policy("{opts["name"]}")`, '
        f"`python -m jaxnav.eval policy={opts['name']} suite=...`.",
        "",
        "## Training",
        "",
        f"- Algorithm: {meta['algorithm']}; network "
        + ", ".join(f"{k} {meta['network'][k]}" for k in NETWORK if k in meta["network"])
        + ".",
        f"- Robot: dynamics `{meta['env']['dynamics']}`, "
        + ", ".join(f"{k} {_num(v)}" for k, v in meta["robot"].items())
        + f'; observation of {meta["observation"]["size"]} values (README "Observation '
        'layout")'
        + (
            f", the lidar returns beyond the goal hidden within {hide:g} degrees of its "
            "bearing (`observation.hide_beyond_goal`)."
            if (hide := meta["observation"].get("hide_beyond_goal", 0))
            else "."
        )
        + (
            f" The network runs in the goal frame of bearing {gf['bearing_deg']:g} degrees "
            '(policy.json `goal_frame`; README "Exported policies").'
            if (gf := meta.get("goal_frame"))
            else ""
        )
        + (
            " Where the way to the goal is clear it drives straight there (policy.json "
            "`open_space`: "
            + ", ".join(f"{k} {v:g}" for k, v in os_.items())
            + '; README "Exported policies").'
            if (os_ := meta.get("open_space"))
            else ""
        )
        + (
            " Actions pass through the velocity filter (policy.json `velocity_filter`: "
            + ", ".join(f"{k} {v}" if isinstance(v, bool) else f"{k} {v:g}" for k, v in vf.items())
            + '; README "Exported policies").'
            if (vf := meta.get("velocity_filter"))
            else ""
        ),
        f"- Command: `{training['command']}` (config: `config.yaml` beside this card).",
        f"- {training['env_steps']:,} env steps in {minutes:.1f} min on {training['machine']} "
        f"(code at commit {commit}); exported: `{opts['file']}.npz`.",
        "",
        "## Frozen suites (perfect sensors)",
        "",
        f"`{suites.get('command')}`",
        "",
        "Rates per robot-episode with 95% Wilson intervals; other metrics mean [95% CI]. "
        "Paths in the commands are the machine's that made the card; "
        "`scripts/train_pretrained.sh` runs the same ones under `runs/pretrained`.",
        "",
        *suite_rows(results),
        "",
    ]
    if others:
        md += [
            "## Side by side with the baselines (same worlds)",
            "",
            "Success / failure (collision or timeout) / 90th-percentile extra time over the "
            "straight-line time at top speed (s, arrived robots).",
            "",
            *baseline_rows(results, others),
            "",
        ]
    rrows = robustness_rows(robust.get("results", []))
    if rrows:
        md += [
            "## Robustness (success; Δ points against perfect sensors, paired 95% CI)",
            "",
            f"`{robust.get('command')}`",
            "",
            *rrows,
            "",
        ]
    md += [
        "## Known failure modes",
        "",
        notes,
        "",
    ]
    if (dest / "failures.png").exists():
        md += ["![failures](failures.png)", ""]
    md += [
        "## CI check",
        "",
        "`tests/test_policies.py` checks every file's sha256 (`card.json`) and reruns these "
        "(perfect sensors, the suites' first episodes): success and collision must come out "
        "as recorded, to within two robot-episodes, and inside the recorded 95% interval:",
        "",
        "| suite | episodes | success [95% CI] | collision |",
        "| --- | ---: | ---: | ---: |",
        *(
            f"| {c['suite']} | {c['episodes']} | {c['success']:.3f} "
            f"[{c['ci_low']:.3f}, {c['ci_high']:.3f}] | {c['collision']:.3f} |"
            for c in checks
        ),
        "",
    ]
    (dest / "MODEL_CARD.md").write_text("\n".join(md))
    print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    run_main(main)
