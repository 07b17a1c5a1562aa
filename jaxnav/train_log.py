"""What a training run logs: ``metrics.jsonl`` rows, the progress bar and TensorBoard.

``metrics.jsonl`` holds one JSON object per line:

* ``kind: train``, one per seed and update: ``seed``, ``update``, ``env_steps``, ``sps``,
  ``episodes`` (finished in that update), the per-update episode means ``return``,
  ``success``, ``collision``, ``timeout``, ``length`` (null without finished episodes),
  ``reward/<term>`` (mean weighted term per agent-step) and the learner's own metrics
  (``loss``, ...).
* ``kind: eval``, one per seed and held-out evaluation: ``eval/<key>``.

This module needs no JAX: the plots and scripts use it too.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

EPISODE_KEYS = ("return", "success", "collision", "timeout", "length")


def read_metrics(run_dir: str | Path) -> list[dict]:
    """The rows of ``<run_dir>/metrics.jsonl`` ([] if there is none)."""
    path = Path(run_dir) / "metrics.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def summarize(m: dict, seed: int, k: int) -> dict:
    """Per-update metrics of seed index ``seed``, update ``k`` within a chunk (arrays
    (S, K) of per-update sums, as :func:`jaxnav.algorithms.base.step_stats` gives them),
    made readable: episode means (None without finished episodes), reward terms per
    agent-step and the learner's own metrics as they are."""
    row = {key: float(v[seed, k]) for key, v in m.items()}
    n = row.pop("episodes")
    out = {"episodes": int(n)}
    for key in EPISODE_KEYS:
        s = row.pop(f"{key}_sum")
        out[key] = s / n if n > 0 else None
    active = max(row.pop("active_steps"), 1.0)
    for key in list(row):
        if key.startswith("reward/"):
            out[key] = row.pop(key) / active  # mean weighted term per agent-step
    out.update(row)
    return out


def postfix(sps: float, last: dict) -> str:
    """The progress bar's text: throughput and seed 0's last update's episode means."""
    return (
        f"sps={sps:,.0f} ret={_fmt(last['return'])} succ={_fmt(last['success'])} "
        f"coll={_fmt(last['collision'])}"
    )


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.3g}"


class TrainLog:
    """Writes a run's train and eval rows, TensorBoard scalars (seed 0's training
    metrics, every seed's evaluations) and the progress bar.

    Create it early (a missing tensorboardX fails before any compile), then
    :meth:`start` it with the metrics file.
    """

    def __init__(
        self,
        run_dir: Path,
        seeds: Sequence[int],
        tensorboard: bool = False,
        progress: bool = True,
    ):
        self.seeds = list(seeds)
        self.progress = progress
        self.tb = None
        if tensorboard:
            try:
                from tensorboardX import SummaryWriter
            except ImportError:
                from jaxnav.config import ConfigError

                raise ConfigError(
                    "train.tensorboard", "needs tensorboardX: pip install 'jaxnav[tensorboard]'"
                ) from None
            self.tb = SummaryWriter(str(Path(run_dir) / "tensorboard"))
        self._file: TextIO | None = None
        self._bar = None

    def start(
        self,
        file: TextIO,
        steps_per_update: int,
        num_updates: int,
        updates: int,
    ) -> None:
        """Log into ``file`` from update ``updates`` (of ``num_updates``) on."""
        from tqdm import tqdm

        self._file, self.spu = file, steps_per_update
        self._bar = tqdm(
            total=num_updates * steps_per_update,
            initial=updates * steps_per_update,
            unit="step",
            unit_scale=True,
            disable=not self.progress,
            dynamic_ncols=True,
            file=sys.stdout,
        )
        self._t0, self._steps0 = time.perf_counter(), updates * steps_per_update

    def elapsed(self) -> float:
        """Seconds since :meth:`start`."""
        return time.perf_counter() - self._t0

    def train(self, m: dict, first: int) -> None:
        """Rows of one chunk: metrics ``m`` (S, K) of updates ``first + 1 .. first + K``."""
        k = next(iter(m.values())).shape[1]
        last = first + k
        sps = (last * self.spu - self._steps0) / max(self.elapsed(), 1e-9)
        for i, s in enumerate(self.seeds):
            for j in range(k):
                u = first + j + 1
                row = {
                    "kind": "train",
                    "seed": s,
                    "update": u,
                    "env_steps": u * self.spu,
                    "sps": sps,
                    **summarize(m, i, j),
                }
                self._write(row, tb=i == 0)
        self._file.flush()
        self._bar.update(k * self.spu)
        self._bar.set_postfix_str(postfix(sps, summarize(m, 0, k - 1)))

    def eval(self, res: dict, updates: int) -> None:
        """Rows of one held-out evaluation: ``res`` maps names to (S,) values."""
        for i, s in enumerate(self.seeds):
            row = {
                "kind": "eval",
                "seed": s,
                "update": updates,
                "env_steps": updates * self.spu,
                **{f"eval/{key}": float(v[i]) for key, v in res.items()},
            }
            self._write(row, tb=False)
            if self.tb is not None:
                for key, v in row.items():
                    if key.startswith("eval/"):
                        tag = f"{key}/seed{s}" if len(self.seeds) > 1 else key
                        self.tb.add_scalar(tag, v, row["env_steps"])
        self._file.flush()

    def _write(self, row: dict, tb: bool) -> None:
        self._file.write(json.dumps(row) + "\n")
        if tb and self.tb is not None:
            for key, v in row.items():
                if isinstance(v, float):
                    self.tb.add_scalar(key, v, row["env_steps"])

    def close_bar(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def close(self) -> None:
        self.close_bar()
        if self._file is not None:
            self._file.close()
        if self.tb is not None:
            self.tb.close()
