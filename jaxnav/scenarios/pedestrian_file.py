"""Recorded pedestrian trajectories from CSV (``t, id, x, y`` rows; a header line is
optional), replayed with positions interpolated in time. Errors name the file and row."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from jaxnav.config import ConfigError


def load_pedestrian_csv(path: str | Path, max_pedestrians: int) -> tuple[np.ndarray, ...]:
    """Returns ``(times (M, T), xy (M, T, 2), t_start (M,), t_end (M,))`` float32, padded to
    ``max_pedestrians`` tracks (padding never appears) and to the longest track (padded
    times keep increasing, positions stay at the last point)."""

    def fail(msg: str):
        raise ConfigError("env.scenario.pedestrian_file", f"{path}: {msg}")

    try:
        rows = list(csv.reader(Path(path).read_text().splitlines()))
    except OSError as e:
        fail(f"cannot read: {e.strerror}")
    tracks: dict[str, list[tuple[float, float, float]]] = {}
    for i, row in enumerate(rows, start=1):
        if not row or (i == 1 and row[0].strip().lower() == "t"):
            continue
        if len(row) != 4:
            fail(f"row {i}: expected 4 columns t, id, x, y, got {len(row)}")
        try:
            t, x, y = float(row[0]), float(row[2]), float(row[3])
        except ValueError:
            fail(f"row {i}: t, x, y must be numbers, got {row}")
        if not all(math.isfinite(v) for v in (t, x, y)):
            fail(f"row {i}: non-finite value")
        tracks.setdefault(row[1].strip(), []).append((t, x, y))
    if not tracks:
        fail("no rows")
    if len(tracks) > max_pedestrians:
        fail(f"{len(tracks)} pedestrians exceed env.scenario.max_pedestrians={max_pedestrians}")
    longest = max(len(v) for v in tracks.values())
    times = np.zeros((max_pedestrians, longest), np.float32)
    xy = np.zeros((max_pedestrians, longest, 2), np.float32)
    t_start = np.full(max_pedestrians, np.inf, np.float32)
    t_end = np.full(max_pedestrians, -np.inf, np.float32)
    for j, (pid, pts) in enumerate(sorted(tracks.items())):
        pts.sort()
        ts = [p[0] for p in pts]
        if any(b <= a for a, b in zip(ts, ts[1:])):
            fail(f"pedestrian {pid}: timestamps must be distinct")
        n = len(pts)
        times[j, :n] = ts
        times[j, n:] = ts[-1] + np.arange(1, longest - n + 1)
        xy[j, :n] = [(p[1], p[2]) for p in pts]
        xy[j, n:] = xy[j, n - 1]
        t_start[j], t_end[j] = ts[0], ts[-1]
    for j in range(len(tracks), max_pedestrians):
        times[j] = np.arange(longest)
    return times, xy, t_start, t_end
