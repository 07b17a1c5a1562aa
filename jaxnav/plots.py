"""Learning curves from ``metrics.jsonl`` (one or several runs overlaid)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from jaxnav.train_log import ROLLING_KEYS, WINDOW, read_metrics, rolling_values

__all__ = ["plot_learning_curves", "read_metrics", "rolling_of"]


def rolling_of(train: list[dict], window: int = WINDOW) -> list[dict]:
    """The ``rolling/<key>`` values of one seed's train rows (in update order): as
    logged, or computed from the per-update rows for runs logged without them."""
    if window == WINDOW and all(k in r for r in train for k in ROLLING_KEYS):
        return [{k: r[k] for k in ROLLING_KEYS} for r in train]
    return rolling_values(train, window)


def plot_learning_curves(
    run_dirs: Sequence[str | Path], out: str | Path, window: int = WINDOW
) -> Path:
    """Return, success and collision rate vs env steps, one colour per run and seed:
    training episodes as the rolling mean over the last ``window`` finished episodes
    (per-update values faint behind it), held-out evaluations as markers."""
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
            train.sort(key=lambda r: r["update"])
            rolling = rolling_of(train, window)
            ev = [r for r in rows if r.get("seed", 0) == seed and r.get("kind") == "eval"]
            for ax, (key, title) in zip(axes, panels):
                smooth = [(r["env_steps"], v[f"rolling/{key}"]) for r, v in zip(train, rolling)]
                pts = [(x, y) for x, y in smooth if y is not None]
                raw = [(r["env_steps"], r[key]) for r in train if r.get(key) is not None]
                color = None
                if pts:
                    # a lone point (one update with episodes) still shows
                    mark = "." if len(pts) == 1 else None
                    (line,) = ax.plot(*zip(*pts), lw=1.5, marker=mark, label=label)
                    color = line.get_color()
                    ax.plot(*zip(*raw), lw=0.8, alpha=0.25, color=color)
                ept = [(r["env_steps"], r[f"eval/{key}"]) for r in ev if f"eval/{key}" in r]
                if ept:
                    ax.plot(*zip(*ept), "o", color=color, label=f"{label} (eval)")
                ax.set_title(f"{title} (last {window} episodes; per update faint)", fontsize=10)
                ax.set_xlabel("env steps")
    axes[1].set_ylim(-0.02, 1.02)
    axes[2].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
