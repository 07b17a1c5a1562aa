"""Worlds from YAML files, validated at load time.

Format (units m, rad)::

    arena: [6.0, 4.0]          # width, height; the arena spans [0, w] x [0, h]
    arena_walls: true          # add the 4 walls around the arena (default true)
    walls:                     # segments x0, y0, x1, y1
      - [2.0, 0.0, 2.0, 2.5]
    pillars:                   # circles cx, cy, r
      - [4.0, 2.0, 0.3]
    boxes:                     # optional solid blocks xmin, ymin, xmax, ymax
      - [3.0, 3.0, 3.5, 4.0]   # (needs env.scenario.max_boxes >= their number)
    agents:                    # exactly env.num_agents entries
      - start: [0.5, 0.5]
        goal: [5.5, 3.5]
        heading: 0.0           # optional, default: facing the goal
        radius: 0.105          # optional, default: the dynamics preset's
        max_v: 0.22            # optional, default: the dynamics preset's

Every error names the file and the field, e.g.
``world.yaml: agents[1].start: inside pillars[0]``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from jaxnav.config import ConfigError


class WorldFileError(ConfigError):
    """A malformed world file."""

    def __init__(self, file: str | Path, field: str, message: str):
        super().__init__("env.scenario.file", f"{file}: {field}: {message}")


@dataclasses.dataclass(frozen=True)
class WorldFile:
    """A validated world, padded to the configured sizes (NumPy, float32)."""

    segments: np.ndarray  # (S, 4)
    segment_mask: np.ndarray  # (S,)
    circles: np.ndarray  # (C, 3)
    circle_mask: np.ndarray  # (C,)
    boxes: np.ndarray  # (K, 4)
    box_mask: np.ndarray  # (K,)
    arena: np.ndarray  # (2,)
    start: np.ndarray  # (N, 2)
    goal: np.ndarray  # (N, 2)
    heading: np.ndarray  # (N,)
    radius: np.ndarray  # (N,) NaN where the preset's is used
    max_v: np.ndarray  # (N,) NaN where the preset's is used


def _numbers(file, field, value, n) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise WorldFileError(file, field, f"expected a list of {n} numbers, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise WorldFileError(file, field, f"expected numbers, got {v!r}")
        if not math.isfinite(v):
            raise WorldFileError(file, field, f"non-finite coordinate {v!r}")
        out.append(float(v))
    return np.array(out, np.float64)


def _scalar(file, field, value, positive=False) -> float:
    (v,) = _numbers(file, field, [value], 1)
    if positive and v <= 0:
        raise WorldFileError(file, field, f"must be > 0, got {v}")
    return float(v)


def _rows(
    file: str | Path,
    data: dict,
    field: str,
    width: int,
    option: str,
    cap: int,
    noun: str | None = None,
    check: Callable[[np.ndarray], str | None] = lambda row: None,
    first: list[np.ndarray] | None = None,
) -> list[np.ndarray]:
    """``first`` then the rows of ``data[field]``, ``width`` numbers each, every one
    passing ``check`` (it returns the problem, or None); at most ``cap``
    (``env.scenario.<option>``) rows in all, counted as ``noun`` (default: ``field``)."""
    rows = list(first or [])
    for i, v in enumerate(data.get(field) or []):
        row = _numbers(file, f"{field}[{i}]", v, width)
        problem = check(row)
        if problem is not None:
            raise WorldFileError(file, f"{field}[{i}]", problem)
        rows.append(row)
    if len(rows) > cap:
        raise WorldFileError(
            file,
            field,
            f"{len(rows)} {noun or field} exceed env.scenario.{option}={cap}; raise it",
        )
    return rows


def _seg_dist(p: np.ndarray, s: np.ndarray) -> float:
    a, b = s[:2], s[2:]
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0, 1))
    return float(np.linalg.norm(p - (a + t * ab)))


def parse_world(
    data: Any,
    file: str | Path,
    num_agents: int,
    max_segments: int,
    max_circles: int,
    default_radius: float,
    max_boxes: int = 0,
) -> WorldFile:
    """Validate parsed YAML ``data`` and pad it. Raises WorldFileError."""
    if not isinstance(data, dict):
        raise WorldFileError(file, "<top>", "expected a mapping with arena, walls, pillars, agents")
    known = {"arena", "arena_walls", "walls", "pillars", "boxes", "agents"}
    for k in data:
        if k not in known:
            raise WorldFileError(file, str(k), f"unknown field (known: {', '.join(sorted(known))})")
    for k in ("arena", "agents"):
        if k not in data:
            raise WorldFileError(file, k, "missing field")
    arena = _numbers(file, "arena", data["arena"], 2)
    if (arena <= 0).any():
        raise WorldFileError(file, "arena", "width and height must be > 0")
    w, h = arena
    arena_walls = (
        [np.array(s, float) for s in ([0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0])]
        if data.get("arena_walls", True)
        else []
    )
    walls = _rows(
        file,
        data,
        "walls",
        4,
        option="max_segments",
        cap=max_segments,
        noun="segments (arena walls included)",
        first=arena_walls,
    )
    pillars = _rows(
        file,
        data,
        "pillars",
        3,
        option="max_circles",
        cap=max_circles,
        check=lambda c: f"radius must be > 0, got {c[2]}" if c[2] <= 0 else None,
    )
    boxes = _rows(
        file,
        data,
        "boxes",
        4,
        option="max_boxes",
        cap=max_boxes,
        check=lambda b: (
            None if b[0] < b[2] and b[1] < b[3] else "needs xmin < xmax and ymin < ymax"
        ),
    )
    agents = data["agents"]
    if not isinstance(agents, list) or len(agents) != num_agents:
        got = len(agents) if isinstance(agents, list) else agents
        raise WorldFileError(
            file, "agents", f"expected env.num_agents={num_agents} agents, got {got}"
        )
    rows = [
        _agent(file, i, a, arena, default_radius, walls, pillars, boxes)
        for i, a in enumerate(agents)
    ]
    start, goal, heading, radius, max_v = (np.array(col, np.float32) for col in zip(*rows))
    segs, segment_mask = _padded(walls, max_segments, 4)
    circ, circle_mask = _padded(pillars, max_circles, 3)
    box, box_mask = _padded(boxes, max_boxes, 4)
    return WorldFile(
        segments=segs,
        segment_mask=segment_mask,
        circles=circ,
        circle_mask=circle_mask,
        boxes=box,
        box_mask=box_mask,
        arena=arena.astype(np.float32),
        start=start,
        goal=goal,
        heading=heading,
        radius=radius,
        max_v=max_v,
    )


def _padded(rows: list[np.ndarray], n: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, width) float32 rows zero-padded, and the (n,) mask of real rows."""
    out = np.zeros((n, width), np.float32)
    if rows:
        out[: len(rows)] = rows
    return out, np.arange(n) < len(rows)


def _agent(file, i: int, a: Any, arena, default_radius: float, walls, pillars, boxes):
    """(start (2,), goal (2,), heading, radius, max_v) of ``agents[i]``; radius and max_v
    are NaN where the file leaves them to the dynamics preset."""
    if not isinstance(a, dict):
        raise WorldFileError(file, f"agents[{i}]", "expected a mapping with start and goal")
    for k in a:
        if k not in ("start", "goal", "heading", "radius", "max_v"):
            raise WorldFileError(file, f"agents[{i}].{k}", "unknown field")
    for k in ("start", "goal"):
        if k not in a:
            raise WorldFileError(file, f"agents[{i}].{k}", "missing field")
    s = _numbers(file, f"agents[{i}].start", a["start"], 2)
    g = _numbers(file, f"agents[{i}].goal", a["goal"], 2)
    r = _scalar(file, f"agents[{i}].radius", a["radius"], True) if "radius" in a else math.nan
    v = _scalar(file, f"agents[{i}].max_v", a["max_v"], True) if "max_v" in a else math.nan
    hd = (
        _scalar(file, f"agents[{i}].heading", a["heading"])
        if "heading" in a
        else math.atan2(g[1] - s[1], g[0] - s[0])
    )
    rr = default_radius if math.isnan(r) else r
    w, h = arena
    for k, p in (("start", s), ("goal", g)):
        if not (rr <= p[0] <= w - rr and rr <= p[1] <= h - rr):
            raise WorldFileError(file, f"agents[{i}].{k}", f"{p.tolist()} is outside the arena")
        for j, seg in enumerate(walls):
            if _seg_dist(p, seg) < rr:
                raise WorldFileError(file, f"agents[{i}].{k}", f"inside a wall (segment {j})")
        for j, c in enumerate(pillars):
            if np.linalg.norm(p - c[:2]) < rr + c[2]:
                raise WorldFileError(file, f"agents[{i}].{k}", f"inside pillars[{j}]")
        for j, b in enumerate(boxes):
            if np.linalg.norm(p - np.clip(p, b[:2], b[2:])) < rr:
                raise WorldFileError(file, f"agents[{i}].{k}", f"inside boxes[{j}]")
    return s, g, hd, r, v


def load_world_file(
    path: str | Path,
    num_agents: int,
    max_segments: int,
    max_circles: int,
    default_radius: float,
    max_boxes: int = 0,
) -> WorldFile:
    """Read and validate a YAML world file (see the module docstring)."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as e:
        raise WorldFileError(path, "<file>", f"cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise WorldFileError(path, "<file>", f"not valid YAML: {str(e).splitlines()[0]}") from None
    return parse_world(data, path, num_agents, max_segments, max_circles, default_radius, max_boxes)


def world_to_yaml_data(
    segments: np.ndarray,
    segment_mask: np.ndarray,
    circles: np.ndarray,
    circle_mask: np.ndarray,
    arena: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    heading: np.ndarray,
    radius: np.ndarray,
    max_v: np.ndarray,
    boxes: np.ndarray | None = None,
    box_mask: np.ndarray | None = None,
) -> dict[str, Any]:
    """The YAML data of one world (walls written explicitly, arena_walls false)."""
    f = lambda a: [float(x) for x in np.asarray(a).reshape(-1)]
    extra = {}
    if boxes is not None and np.asarray(box_mask).any():
        extra["boxes"] = [f(b) for b, m in zip(boxes, box_mask) if m]
    return {
        "arena": f(arena),
        "arena_walls": False,
        "walls": [f(s) for s, m in zip(segments, segment_mask) if m],
        "pillars": [f(c) for c, m in zip(circles, circle_mask) if m],
        "agents": [
            {
                "start": f(s),
                "goal": f(g),
                "heading": float(h),
                "radius": float(r),
                "max_v": float(v),
            }
            for s, g, h, r, v in zip(start, goal, heading, radius, max_v)
        ],
        **extra,
    }
