"""What a training run logs: ``metrics.jsonl`` rows, rolling episode statistics, the
progress bar and TensorBoard.

``metrics.jsonl`` holds one JSON object per line:

* ``kind: train``, one per seed and update: ``seed``, ``update``, ``env_steps``, ``sps``,
  ``episodes`` (finished in that update), the per-update episode means ``return``,
  ``success``, ``collision``, ``timeout``, ``length`` (null without finished episodes),
  their rolling means ``rolling/<key>`` over the most recent :data:`WINDOW` finished
  episodes of the seed (see :class:`RollingEpisodes`), ``reward/<term>`` (mean weighted
  term per agent-step) and the learner's own metrics (``loss``, ...); in a world
  mixture (``env.scenario.mix``) also, per entry e, ``mix/<e>/episodes``,
  ``mix/<e>/success``, ``mix/<e>/collision`` (that update's) and ``mix/<e>/weight``
  (its draw weight during the update, normalized).
* ``kind: eval``, one per seed and held-out evaluation: ``eval/<key>``.

This module needs no JAX: the plots and scripts use it too.
"""

from __future__ import annotations

import json
import sys
import time
from collections import deque
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TextIO

WINDOW = 100  # finished episodes in the rolling statistics (as Stable-Baselines3's)
EPISODE_KEYS = ("return", "success", "collision", "timeout", "length")
ROLLING_KEYS = tuple(f"rolling/{k}" for k in EPISODE_KEYS)
MIX_KEYS = ("success", "collision")  # per world-mixture entry: mix/<e>/<key>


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
        elif key.startswith("mix/") and key.endswith("/episodes"):  # a world mixture's entry
            e = key[: -len("episodes")]
            ne = row.pop(key)
            out[key] = int(ne)
            for k in MIX_KEYS:
                s = row.pop(f"{e}{k}_sum")
                out[e + k] = s / ne if ne > 0 else None
    out.update(row)
    return out


class RollingEpisodes:
    """Episode means over the most recent finished episodes of one seed.

    Fed one train row per update (:meth:`add`), it keeps each update's episode count and
    sums (``episodes * mean``) and drops the oldest update while the newer ones still
    hold at least ``window`` episodes: the window is the shortest run of most recent
    updates with ``window`` or more episodes (all updates until that many finished).
    Its means are episode-weighted: the window's sums over its episode count. Episodes
    finishing within one update carry no order, so whole updates is as fine as the
    rows allow. Totals are kept incrementally; replaying the same rows (a resume) gives
    the same values to the bit.
    """

    def __init__(self, window: int = WINDOW):
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self.window = window
        self._updates: deque[tuple[int, tuple[float, ...]]] = deque()
        self._episodes = 0
        self._sums = [0.0] * len(EPISODE_KEYS)

    @property
    def episodes(self) -> int:
        """Finished episodes in the window."""
        return self._episodes

    def add(self, row: dict) -> dict:
        """Fold in one update's train row (``episodes`` and the per-update means);
        returns :meth:`values`."""
        n = int(row["episodes"])
        if n > 0:
            sums = tuple(row[k] * n for k in EPISODE_KEYS)
            self._updates.append((n, sums))
            self._episodes += n
            self._sums = [a + b for a, b in zip(self._sums, sums)]
            while self._episodes - self._updates[0][0] >= self.window:
                old_n, old = self._updates.popleft()
                self._episodes -= old_n
                self._sums = [a - b for a, b in zip(self._sums, old)]
        return self.values()

    def values(self) -> dict:
        """``rolling/<key>`` means (None before any episode finished)."""
        n = self._episodes
        return {k: (s / n if n else None) for k, s in zip(ROLLING_KEYS, self._sums)}


def rolling_values(rows: Iterable[dict], window: int = WINDOW) -> list[dict]:
    """The rolling means after each of one seed's train rows (in update order)."""
    win = RollingEpisodes(window)
    return [win.add(r) for r in rows]


def postfix(sps: float, rolling: dict) -> str:
    """The progress bar's text: throughput and seed 0's rolling episode means."""
    return (
        f"sps={sps:,.0f} ret={_fmt(rolling['rolling/return'])} "
        f"succ={_fmt(rolling['rolling/success'])} coll={_fmt(rolling['rolling/collision'])}"
    )


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.3g}"


class TrainLog:
    """Writes a run's train and eval rows, TensorBoard scalars (seed 0's training
    metrics, every seed's evaluations) and the progress bar.

    Create it early (a missing tensorboardX fails before any compile), then
    :meth:`start` it with the metrics file and the rows kept from before a resume
    (they rebuild the rolling windows).
    """

    def __init__(
        self,
        run_dir: Path,
        seeds: Sequence[int],
        tensorboard: bool = False,
        progress: bool = True,
        window: int = WINDOW,
    ):
        self.seeds = list(seeds)
        self.progress = progress
        self.window = window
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
        kept_rows: list[dict],
        steps_per_update: int,
        num_updates: int,
        updates: int,
    ) -> None:
        """Log into ``file`` from update ``updates`` (of ``num_updates``) on."""
        from tqdm import tqdm

        self._file, self.spu = file, steps_per_update
        self.rolling = {s: RollingEpisodes(self.window) for s in self.seeds}
        for r in kept_rows:
            if r.get("kind") == "train" and r.get("seed") in self.rolling:
                self.rolling[r["seed"]].add(r)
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

    def train(self, m: dict, first: int, extra: list[dict] | None = None) -> None:
        """Rows of one chunk: metrics ``m`` (S, K) of updates ``first + 1 .. first + K``;
        ``extra`` (one dict per seed, e.g. world-mixture weights) joins each of its rows."""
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
                    **(extra[i] if extra else {}),
                }
                row.update(self.rolling[s].add(row))
                self._write(row, tb=i == 0)
        self._file.flush()
        self._bar.update(k * self.spu)
        self._bar.set_postfix_str(postfix(sps, self.rolling[self.seeds[0]].values()))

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
