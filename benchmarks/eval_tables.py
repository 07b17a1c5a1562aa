"""Condense ``python -m jaxnav.eval`` outputs into the matrices of RESULTS.md.

    python benchmarks/eval_tables.py EVAL_DIR [EVAL_DIR ...]

Prints, per directory, a markdown table suite x controller with per-agent success /
collision rates (and the success's 95% interval), then the robustness rows if any.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from jaxnav.eval.report import robustness_cell  # noqa: E402


def matrix(results: list[dict]) -> str:
    controllers = list(dict.fromkeys(r["controller"] for r in results))
    suites = list(dict.fromkeys(r["suite"] for r in results))
    cell = {(r["suite"], r["controller"]): r["aggregate"] for r in results}
    lines = [
        "| suite (episodes) | " + " | ".join(controllers) + " |",
        "| --- |" + " ---: |" * len(controllers),
    ]
    eps = {r["suite"]: r["episodes"] for r in results}
    for s in suites:
        row = []
        for c in controllers:
            a = cell.get((s, c))
            if a is None:
                row.append("-")
                continue
            su, co = a["success"], a["collision"]
            row.append(
                f"{su['mean']:.3f} [{su['ci_low']:.2f}, {su['ci_high']:.2f}] / {co['mean']:.3f}"
            )
        lines.append(f"| {s} ({eps[s]}) | " + " | ".join(row) + " |")
    return "\n".join(lines)


def robustness(results: list[dict]) -> str:
    rows = [r for r in results if r.get("robustness")]
    if not rows:
        return ""
    names = list(rows[0]["robustness"])
    lines = [
        "| controller | suite | " + " | ".join(names) + " |",
        "| --- | --- |" + " ---: |" * len(names),
    ]
    for r in rows:
        cells = [robustness_cell(n, r["robustness"][n]) for n in names]
        lines.append(f"| {r['controller']} | {r['suite']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    for d in argv:
        data = json.loads((Path(d) / "eval.json").read_text())
        print(f"### {d}\n\n`{data['command']}`\n")
        print(matrix(data["results"]))
        rob = robustness(data["results"])
        if rob:
            print("\n" + rob)
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
