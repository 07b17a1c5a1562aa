"""What an evaluation writes: the console table, ``eval.json`` and ``report.md``."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

import jaxnav
from jaxnav.config import to_dict
from jaxnav.eval.evaluate import SuiteResult

# the columns of the console and markdown tables, in order
TABLE = (
    "success",
    "collision",
    "timeout",
    "no_progress",
    "time_to_goal",
    "extra_time",
    "path_ratio_astar",
    "spl",
    "sharp_turns_per_10m",
    "velocity_fluctuation",
    "min_clearance",
    "discomfort",
)


def _units() -> dict[str, str]:
    from jaxnav.eval.metrics import METRICS

    return {k: m.unit for k, m in METRICS.items()}


def _finite(x: Any) -> Any:
    """JSON-safe: NaN and inf become null, NumPy scalars plain numbers."""
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    if isinstance(x, (np.generic,)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def result_record(r: SuiteResult, extra: dict | None = None) -> dict:
    """One (controller, suite) entry of eval.json, per-episode values included."""
    from jaxnav.eval.metrics import failures_summary, field_acceptance

    extra = extra or {}
    robust = extra.get("robustness")
    # field acceptance wants the success lost under drift as a fraction (clean - drift)
    drift = -robust["drift"]["delta"]["mean"] / 100 if robust else None
    t = r.traj
    return {
        "controller": r.controller,
        "suite": r.suite,
        "suite_version": r.version,
        "episodes": t.num_episodes,
        "agents": t.num_agents,
        "max_steps": r.env.max_steps,
        "dt": r.env.dt,
        "wall_s": round(r.wall_s, 2),
        "compile_s": round(r.compile_s, 2),
        "astar_s": round(r.astar_s, 2),
        "aggregate": r.aggregate,
        "failures": failures_summary(r.aggregate),
        "field_acceptance": field_acceptance(r.aggregate, drift),
        **extra,
        "env": to_dict(r.env),
        "per_episode": {
            "key": r.keys.tolist(),
            **{k: np.round(v.astype(np.float64), 4) for k, v in r.metrics.items()},
        },
    }


def write_json(path: Path, records: list[dict], meta: dict) -> Path:
    data = {
        "jaxnav_version": jaxnav.__version__,
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        **meta,
        "results": records,
    }
    path.write_text(json.dumps(_finite(data), indent=1))
    return path


def console_table(records: list[dict]) -> str:
    """A fixed-width table: controller, suite, rates with 95% CIs, times and path."""
    head = (
        f"{'controller':<22} {'suite':<17} {'success [95% CI]':>21} {'collision':>9} "
        f"{'timeout':>8} {'extra time s':>12} {'path/A*':>8} {'sharp/10m':>9} {'wall s':>7}"
    )
    lines = [head, "-" * len(head)]
    for rec in records:
        a = rec["aggregate"]
        s = a["success"]
        num = lambda k, f="{:.3f}", a=a: (
            "n/a" if _nan(a.get(k, {}).get("mean")) else f.format(a[k]["mean"])
        )
        lines.append(
            f"{rec['controller'][:22]:<22} {rec['suite'][:17]:<17} "
            f"{s['mean']:.3f} [{s['ci_low']:.3f}, {s['ci_high']:.3f}] "
            f"{num('collision'):>9} {num('timeout'):>8} {num('extra_time', '{:.1f}'):>12} "
            f"{num('path_ratio_astar'):>8} {num('sharp_turns_per_10m', '{:.1f}'):>9} "
            f"{rec['wall_s']:>7.1f}"
        )
    return "\n".join(lines)


def _nan(x) -> bool:
    return x is None or (isinstance(x, float) and not math.isfinite(x))


def robustness_cell(name: str, v: dict) -> str:
    """ "success (Δ points [95% CI])" of one robustness run ("success" alone for clean)."""
    if name == "clean":
        return f"{v['success']:.3f}"
    d = v["delta"]
    return f"{v['success']:.3f} ({d['mean']:+.1f} [{d['ci_low']:+.1f}, {d['ci_high']:+.1f}])"


def write_markdown(path: Path, records: list[dict], meta: dict, pictures: dict) -> Path:
    """report.md: the tables (suite x metric, 95% CIs), field acceptance, robustness,
    failure probes and the pictures, readable on GitHub."""
    from jaxnav.eval.pictures import markdown_table

    units = _units()
    out = [
        "# jaxnav evaluation",
        "",
        f"`{meta['command']}`",
        "",
        f"jaxnav {jaxnav.__version__}, {time.strftime('%Y-%m-%d')}; seed {meta['seed']}. "
        "Rates are per agent-episode with 95% Wilson intervals; other metrics mean "
        "[95% CI] over the agent-episodes where they are defined.",
        "",
        "## Results",
        "",
    ]
    rows = [{"controller": r["controller"], "suite": r["suite"], **r["aggregate"]} for r in records]
    digits = {"time_to_goal": 1, "extra_time": 1, "sharp_turns_per_10m": 2}
    out.append(markdown_table(rows, TABLE, units, ("controller", "suite"), digits))
    out += [
        "",
        "GA3C-CADRL style: "
        + "; ".join(f"{r['controller']} on {r['suite']}: {r['failures']}" for r in records),
        "",
    ]
    out += ["## Field acceptance", ""]
    checks = list(records[0]["field_acceptance"]) if records else []
    out.append("| controller | suite | " + " | ".join(checks) + " |")
    out.append("| --- | --- |" + " --- |" * len(checks))
    for r in records:
        cells = []
        for c in checks:
            v = r["field_acceptance"][c]
            verdict = {True: "pass", False: "**fail**"}.get(v.get("pass"), "n/a")
            val = v.get("value")
            cells.append(verdict if _nan(val) else f"{verdict} ({val:.3g})")
        out.append(f"| {r['controller']} | {r['suite']} | " + " | ".join(cells) + " |")
    out.append("")
    robust = [r for r in records if r.get("robustness")]
    if robust:
        names = list(robust[0]["robustness"])
        out += [
            "## Robustness (success; Δ in points against clean sensors, paired 95% CI)",
            "",
            "| controller | suite | " + " | ".join(names) + " |",
            "| --- | --- |" + " ---: |" * len(names),
        ]
        for r in robust:
            cells = [robustness_cell(n, r["robustness"][n]) for n in names]
            out.append(f"| {r['controller']} | {r['suite']} | " + " | ".join(cells) + " |")
        out.append("")
    bounded = [r for r in records if r.get("ceiling")]
    if bounded:
        out += [
            "## Success ceiling",
            "",
            "The most any controller within the robot's limits (its top speed; a "
            "forward-only diff drive's turn rate) could reach on these worlds, knowing "
            "the pedestrians' future (a sound upper bound, "
            "`jaxnav.eval.feasibility`): *trapped*, every way collides; *too far*, the "
            "time limit runs out first.",
            "",
            "| controller | suite | success | ceiling | trapped | too far |",
            "| --- | --- | ---: | ---: | ---: | ---: |",
        ]
        for r in bounded:
            c = r["ceiling"]
            out.append(
                f"| {r['controller']} | {r['suite']} | {r['aggregate']['success']['mean']:.3f} | "
                f"{c['success']:.3f} | {c['trapped']:.3f} | {c['too_far']:.3f} |"
            )
        out.append("")
    probes = [r for r in records if r.get("vulnerability")]
    if probes:
        out += [
            "## Vulnerability probe",
            "",
            "For each collision, the observations of the last second before impact, each "
            "perturbed many times (Gaussian, std 0.02 m on every range): the fraction of "
            "perturbed states whose action still collides on the next step.",
            "",
            "| controller | suite | collisions probed | states | fragile fraction | "
            "by steps before impact (0 = the impact step) |",
            "| --- | --- | ---: | ---: | ---: | --- |",
        ]
        for r in probes:
            v = r["vulnerability"]
            by = ", ".join(f"{k}: {f:.2f}" for k, f in v["by_steps_before_impact"].items())
            out.append(
                f"| {r['controller']} | {r['suite']} | {v['collisions']} | {v['states']} | "
                f"{v['fragile_fraction']:.3f} | {by} |"
            )
        out.append("")
    if pictures:
        out += ["## Pictures", ""]
        for title, files in pictures.items():
            out += [f"### {title}", ""]
            out += [f"![{Path(f).stem}]({Path(f).name})" for f in files]
            out.append("")
    path.write_text("\n".join(out))
    return path
