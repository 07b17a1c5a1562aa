"""A run directory and what lives in it::

    config.yaml            the resolved config (written first)
    checkpoints/           step-numbered snapshots (the newest train.keep_checkpoints)
    best/                  the snapshot with the best held-out success
    metrics.jsonl          train and eval rows (:mod:`jaxnav.train_log`)
    summary.json           the last session's totals and final evaluation
    policy.npz/.json       the final policy (policy_seed<N>.* for further seeds)
    policy_best.npz/.json  the best evaluated policy
    learning_curves.png    :func:`jaxnav.plots.plot_learning_curves`
    tensorboard/           with train.tensorboard

:func:`load_run` reads a finished (or interrupted) run back.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TextIO

import jax
import jax.numpy as jnp

import jaxnav
from jaxnav.algorithms import make_algorithm
from jaxnav.algorithms.base import init_over_seeds
from jaxnav.checkpoint import CheckpointDir
from jaxnav.config import Config, ConfigError, save_config
from jaxnav.train_log import read_metrics


class RunDir:
    """Paths and files of one run directory (see the module docstring)."""

    def __init__(self, path: str | Path, keep_checkpoints: int = 1):
        self.path = Path(path)
        self.checkpoints = CheckpointDir(self.path / "checkpoints", keep_checkpoints)
        self.best = CheckpointDir(self.path / "best", 1)
        self.metrics = self.path / "metrics.jsonl"

    @classmethod
    def create(cls, path: str | Path, cfg: Config) -> RunDir:
        """Make the directory (or reuse it) and write the resolved config."""
        rd = cls(path, cfg.train.keep_checkpoints)
        rd.path.mkdir(parents=True, exist_ok=True)
        save_config(cfg, rd.path / "config.yaml")
        return rd

    # -- checkpoints ----------------------------------------------------------------
    def save(
        self,
        to: CheckpointDir,
        algo,
        state: Any,
        updates: int,
        best_success: float,
        extra: dict | None = None,
    ):
        """Snapshot ``state`` (seed-batched) after ``updates`` updates into ``to``;
        ``extra`` (JSON data, e.g. a curriculum's state) joins its meta.json."""
        steps = updates * algo.steps_per_update
        meta = {"updates": updates, "best_success": best_success, "env_steps": steps}
        meta.update(extra or {})
        to.save(steps, algo.checkpoint_state(state), meta)

    def restore(self, algo, template: Any, which: CheckpointDir | None = None):
        """(state, meta) of the newest readable snapshot in ``which`` (default
        checkpoints/) in the structure of ``template`` (a fresh state), or None."""
        restored = (which or self.checkpoints).restore_latest(algo.checkpoint_state(template))
        if restored is None:
            return None
        return algo.from_checkpoint(template, restored[1]), restored[2]

    # -- files ------------------------------------------------------------------------
    def open_metrics(self, kept_updates: int) -> tuple[TextIO, list[dict]]:
        """``metrics.jsonl`` opened for appending, keeping only the rows of the first
        ``kept_updates`` updates (those of a resumed checkpoint; rows written after it
        will be written again), and the rows kept."""
        rows = []  # a fresh start: whatever was there goes, unread
        if kept_updates:
            rows = [r for r in read_metrics(self.path) if r["update"] <= kept_updates]
        self.metrics.write_text("".join(json.dumps(r) + "\n" for r in rows))
        return self.metrics.open("a"), rows

    def write_summary(self, summary: dict) -> None:
        (self.path / "summary.json").write_text(json.dumps(summary, indent=1))

    def policies(self, algo, state: Any) -> list[tuple[Path, Any]]:
        """(export path stem, seed-batched state) of the final policy and, if a best
        snapshot exists, of the best one."""
        out = [(self.path / "policy", state)]
        best = self.restore(algo, state, self.best)
        if best is not None:
            out.append((self.path / "policy_best", best[0]))
        return out

    def plot(self) -> Path | None:
        """Redraw ``learning_curves.png`` (None without metrics)."""
        if not read_metrics(self.path):
            return None
        from jaxnav.plots import plot_learning_curves

        return plot_learning_curves([self.path], self.path / "learning_curves.png")


def load_run(run_dir: str | Path, which: str = "latest"):
    """(cfg, env, algo, state) of a run's checkpoint, seed axis kept.

    ``which``: ``latest``, ``best`` (best held-out success) or a step number.
    """
    rd = RunDir(run_dir)
    if not (rd.path / "config.yaml").exists():
        raise ConfigError("run_dir", f"{rd.path} is not a run directory (no config.yaml)")
    cfg = jaxnav.load_config(rd.path / "config.yaml")
    env, env_params = jaxnav.make_env(cfg.env)
    algo = make_algorithm(cfg, env, env_params)
    seeds = jnp.stack([jax.random.PRNGKey(cfg.train.seed + i) for i in range(cfg.train.num_seeds)])
    template = jax.jit(lambda k: init_over_seeds(algo.init, k))(seeds)
    ck = rd.best if which == "best" else rd.checkpoints
    if which in ("latest", "best"):
        restored = rd.restore(algo, template, ck)
        if restored is None:
            raise ConfigError("checkpoint", f"{rd.path} has no readable {which} checkpoint")
        return cfg, env, algo, restored[0]
    if not which.isdigit() or int(which) not in ck.steps():
        raise ConfigError(
            "checkpoint",
            f"no checkpoint {which!r} in {ck.dir} (steps: {ck.steps()}; or use latest or best)",
        )
    saved = ck.restore(int(which), algo.checkpoint_state(template))[0]
    return cfg, env, algo, algo.from_checkpoint(template, saved)
