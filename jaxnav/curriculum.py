"""Curricula over a world mixture (``train.curriculum``): host-side, pure Python.

A :class:`Curriculum` is fed each update's per-entry episode sums (as the training
metrics ``mix/<e>/episodes``, ``mix/<e>/success_sum``, ``mix/<e>/collision_sum`` give
them) and answers the draw probabilities of the entries for the next chunk. Its state
is plain JSON (:meth:`state_dict`), kept in checkpoints so a resumed run continues
with the very same weights. :class:`WorldMix` is what the host loop holds: every
seed's weights and curriculum.

Modes:

* ``ladder``: the entries open in their ``mix`` order. Entry k+1 opens once entry k's
  training success over its most recent ``window`` episodes (a full window) reaches
  ``promote_at``. Open entries at or above ``promote_at`` (mastered, behind the
  frontier) keep a probability of ``floor`` each, so they are rehearsed; the other
  open entries share the rest in proportion to their configured weights.
* ``success``: every entry is open and weighted by ``weight * (1 - success)`` (an entry
  without finished episodes counts as success 0), each with at least ``floor``
  (prioritized levels) and at most ``cap`` (the excess goes to the others in
  proportion).
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from jaxnav.config import CurriculumConfig

STATS = ("episodes", "success_sum", "collision_sum")


class EntryWindow:
    """One entry's most recent finished episodes, in whole updates: the shortest run of
    most recent updates holding at least ``window`` episodes (all of them until then),
    like :class:`jaxnav.train_log.RollingEpisodes`."""

    def __init__(self, window: int):
        self.window = window
        self.updates: deque[tuple[float, float, float]] = deque()  # (n, successes, collisions)

    def add(self, n: float, success: float, collision: float) -> None:
        if n <= 0:
            return
        self.updates.append((float(n), float(success), float(collision)))
        while self.episodes - self.updates[0][0] >= self.window:
            self.updates.popleft()

    @property
    def episodes(self) -> float:
        return sum(u[0] for u in self.updates)

    @property
    def full(self) -> bool:
        """Whether the window holds ``window`` episodes."""
        return self.episodes >= self.window

    def rate(self, k: int) -> float:
        """Mean of field k (1 success, 2 collision) over the window; 0 when empty."""
        n = self.episodes
        return sum(u[k] for u in self.updates) / n if n > 0 else 0.0


def _capped(p: np.ndarray, cap: float) -> np.ndarray:
    """(E,) probabilities with none above ``cap`` (needs ``cap * E >= 1``): each capped
    entry's excess is shared by the uncapped ones in proportion to their probability,
    repeated until none is over (at most E rounds)."""
    p = p.copy()
    for _ in range(len(p)):
        over = p > cap + 1e-12
        if not over.any():
            break
        excess = float(np.sum(p[over] - cap))
        p[over] = cap
        free = p < cap - 1e-12
        share = p[free] if p[free].sum() > 0 else np.ones(int(free.sum()))
        p[free] += excess * share / share.sum()
    return p


class Curriculum:
    """Draw probabilities over E mixture entries, from their training success.

    Args:
        cfg: the ``train.curriculum`` section (``mode`` ladder or success).
        weights: (E,) the entries' configured weights.
    """

    def __init__(self, cfg: CurriculumConfig, weights: Sequence[float]):
        if cfg.mode not in ("ladder", "success"):
            raise ValueError(f"no curriculum for mode {cfg.mode!r}")
        self.cfg = cfg
        self.base = np.asarray(weights, np.float64)
        if cfg.mode == "success" and cfg.cap * len(self.base) < 1:
            raise ValueError(f"cap {cfg.cap} * {len(self.base)} entries must be >= 1")
        self.windows = [EntryWindow(cfg.window) for _ in self.base]
        self.opened = 1 if cfg.mode == "ladder" else len(self.base)
        self.weights = self._weights()

    @property
    def size(self) -> int:
        return len(self.base)

    def success(self) -> np.ndarray:
        """(E,) training success over each entry's window."""
        return np.asarray([w.rate(1) for w in self.windows])

    def update(self, episodes: Any, successes: Any, collisions: Any) -> np.ndarray:
        """Fold in U updates' per-entry sums, each (U, E) (or (E,) for one update), and
        return the (E,) probabilities for what follows (also :attr:`weights`)."""
        rows = [np.atleast_2d(np.asarray(x, np.float64)) for x in (episodes, successes, collisions)]
        for n, s, c in zip(*rows):
            for w, ne, se, ce in zip(self.windows, n, s, c):
                w.add(ne, se, ce)
        if self.cfg.mode == "ladder" and self.opened < self.size:
            last = self.windows[self.opened - 1]
            if last.full and last.rate(1) >= self.cfg.promote_at:
                self.opened += 1  # one stage per update call: the new one starts unseen
        self.weights = self._weights()
        return self.weights

    def _weights(self) -> np.ndarray:
        e, floor = self.size, self.cfg.floor
        succ = self.success()
        if self.cfg.mode == "success":
            q = self.base * (1.0 - succ)
            q = q if q.sum() > 0 else self.base  # everything solved: the configured mix
            return _capped(floor + (1.0 - e * floor) * q / q.sum(), self.cfg.cap)
        p = np.zeros(e)
        open_ = np.arange(e) < self.opened
        mastered = (
            open_ & np.asarray([w.full for w in self.windows]) & (succ >= self.cfg.promote_at)
        )
        learning = open_ & ~mastered
        if not learning.any():  # the whole ladder solved: the configured mix of it
            learning, mastered = open_, np.zeros(e, bool)
        p[mastered] = floor
        q = np.where(learning, self.base, 0.0)
        q = q if q.sum() > 0 else learning.astype(np.float64)
        p += (1.0 - p.sum()) * q / q.sum()
        return p

    def state_dict(self) -> dict:
        """The state as JSON-able data (floats round-trip exactly through ``json``)."""
        return {
            "mode": self.cfg.mode,
            "opened": self.opened,
            "windows": [[list(u) for u in w.updates] for w in self.windows],
        }

    def load_state_dict(self, state: dict) -> None:
        """Continue from :meth:`state_dict`'s data."""
        if state["mode"] != self.cfg.mode or len(state["windows"]) != self.size:
            raise ValueError(
                f"a {state['mode']} curriculum over {len(state['windows'])} entries cannot "
                f"resume as {self.cfg.mode} over {self.size}"
            )
        self.opened = int(state["opened"])
        for w, ups in zip(self.windows, state["windows"]):
            w.updates = deque(tuple(float(v) for v in u) for u in ups)
        self.weights = self._weights()


def entry_sums(m: dict, seed: int, size: int) -> tuple[np.ndarray, ...]:
    """(episodes, success_sum, collision_sum), each (K, E), of seed index ``seed`` from a
    chunk's metrics ``m`` (arrays (S, K) keyed ``mix/<e>/<stat>``)."""
    return tuple(
        np.stack([np.asarray(m[f"mix/{e}/{k}"])[seed] for e in range(size)], axis=-1) for k in STATS
    )


class WorldMix:
    """The host side of a world mixture: each seed's draw weights, its curriculum
    (``train.curriculum``, None for fixed weights) and what is logged and saved of them.

    Attributes:
        weights: (S, E) each seed's draw probabilities for the next chunk.
    """

    def __init__(self, base: np.ndarray, curricula: list[Curriculum] | None, num_seeds: int):
        self.size = len(base)
        self.curricula = curricula
        fixed = np.asarray(base, np.float64) / np.sum(base)
        self.weights = np.stack(
            [c.weights for c in curricula] if curricula else [fixed] * num_seeds
        )

    @classmethod
    def of(cls, cfg: Any, mixture: Any, num_seeds: int) -> WorldMix | None:
        """The mixture of run config ``cfg`` (None without ``env.scenario.mix``);
        ``mixture`` is the env's :class:`jaxnav.scenarios.mixture.Mixture` (or None)."""
        if mixture is None:
            return None
        cur = cfg.train.curriculum
        curricula = None
        if cur.mode != "none":
            curricula = [Curriculum(cur, mixture.weights) for _ in range(num_seeds)]
        return cls(mixture.weights, curricula, num_seeds)

    def log_rows(self) -> list[dict]:
        """Per seed, ``mix/<e>/weight`` of the chunk just run (its rows log them)."""
        return [{f"mix/{e}/weight": float(w[e]) for e in range(self.size)} for w in self.weights]

    def update(self, m: dict) -> None:
        """Fold in one chunk's metrics (S, K): the curricula's next weights."""
        if self.curricula:
            self.weights = np.stack(
                [c.update(*entry_sums(m, i, self.size)) for i, c in enumerate(self.curricula)]
            )

    def state_dict(self) -> dict:
        return {"curricula": [c.state_dict() for c in self.curricula or []]}

    def load(self, topo: Any, state: dict | None) -> None:
        """Continue from a checkpoint's ``state`` (read on process 0 and broadcast over
        ``topo``, a :class:`jaxnav.distributed.Topology`)."""
        if topo.num_processes > 1:  # JSON bytes from process 0, its length first
            raw = np.frombuffer(json.dumps(state).encode(), np.uint8) if topo.is_main else None
            n = int(topo.broadcast(np.asarray(0 if raw is None else raw.size, np.int64)))
            buf = topo.broadcast(raw if raw is not None else np.zeros(n, np.uint8))
            state = json.loads(np.asarray(buf).tobytes().decode())
        if not self.curricula or not state:  # fixed weights (or a run saved without)
            return
        for c, saved in zip(self.curricula, state["curricula"]):
            c.load_state_dict(saved)
        self.weights = np.stack([c.weights for c in self.curricula])


__all__ = ["Curriculum", "EntryWindow", "WorldMix", "entry_sums"]
