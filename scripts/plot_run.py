"""Redraw learning curves of one run, or overlay several.

python scripts/plot_run.py RUN_DIR [RUN_DIR ...] [out=learning_curves.png]
"""

from __future__ import annotations

from pathlib import Path

from jaxnav.cli import run_main
from jaxnav.config import ConfigError
from jaxnav.plots import plot_learning_curves, read_metrics


def main(argv: list[str]) -> int:
    runs = [a for a in argv if not a.startswith("out=")]
    outs = [a[4:] for a in argv if a.startswith("out=")]
    if not runs:
        raise ConfigError("RUN_DIR", "give at least one run directory")
    for r in runs:
        if not read_metrics(r):
            raise ConfigError("RUN_DIR", f"{r} has no metrics.jsonl")
    out = outs[-1] if outs else str(Path(runs[0]) / "learning_curves.png")
    print(f"wrote {plot_learning_curves(runs, out)}")
    return 0


if __name__ == "__main__":
    run_main(main)
