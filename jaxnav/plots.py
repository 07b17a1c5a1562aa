"""Learning curves from ``metrics.jsonl`` (one or several runs overlaid)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from jaxnav.train_log import read_metrics

__all__ = ["plot_learning_curves", "read_metrics"]


def plot_learning_curves(run_dirs: Sequence[str | Path], out: str | Path) -> Path:
    """Return, success and collision rate vs env steps (training episodes as lines,
    held-out evaluations as markers), one colour per run and seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    panels = (
        ("return", "episode return"),
        ("success", "success rate"),
        ("collision", "collision rate"),
    )
    for run in run_dirs:
        rows = read_metrics(run)
        seeds = sorted({r.get("seed", 0) for r in rows})
        for seed in seeds:
            label = f"{Path(run).name}" + (f" seed {seed}" if len(seeds) > 1 else "")
            train = [r for r in rows if r.get("seed", 0) == seed and r.get("kind") == "train"]
            ev = [r for r in rows if r.get("seed", 0) == seed and r.get("kind") == "eval"]
            for ax, (key, title) in zip(axes, panels):
                pts = [(r["env_steps"], r[key]) for r in train if r.get(key) is not None]
                line = None
                if pts:
                    (line,) = ax.plot(*zip(*pts), lw=1, label=label)
                ept = [(r["env_steps"], r[f"eval/{key}"]) for r in ev if f"eval/{key}" in r]
                if ept:
                    ax.plot(
                        *zip(*ept),
                        "o",
                        color=line.get_color() if line else None,
                        label=f"{label} (eval)",
                    )
                ax.set_title(title)
                ax.set_xlabel("env steps")
    axes[1].set_ylim(-0.02, 1.02)
    axes[2].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
