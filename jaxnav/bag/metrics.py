"""A robot's bag scored by the evaluation's own metric functions.

The bag becomes :class:`~jaxnav.eval.trajectory.Trajectories` with one episode and one
agent, and :mod:`jaxnav.eval.metrics` scores it, so a field run and a simulated run are
measured by the same code. Two time axes, because odometry and scans arrive at their own
rates: the *motion* trajectory steps once per odometry message (positions, measured
velocity), the *sensing* trajectory once per scan (nearest return, clearance).

Bag-specific choices:

* ``vel[t]`` of step t is the odometry twist of message t (the measured velocity at the
  step's start), rotated to the world frame; the last message only ends the path.
* The scan is taken to be measured from the robot centre (as the simulator's lidar):
  clearance = nearest valid return - ``radius``. A scan frame offset from the base
  shifts both by the offset.
* The A* reference (``--map``) runs from the first to the last odometry position,
  read as map coordinates: right when the odometry frame is the map frame (a simulator,
  or a robot whose odometry starts at the map's origin pose).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from jaxnav.bag.reader import Odometry, Scans
from jaxnav.config import ConfigError
from jaxnav.deploy.observation import scan_readings
from jaxnav.eval import metrics as M
from jaxnav.eval.trajectory import Trajectories

DEFAULT_RADIUS = 0.105  # m, TurtleBot3 Burger (the seeds' robots)


def scan_nearest(scans: Scans) -> np.ndarray:
    """(S,) nearest valid return of each scan in any direction (m; inf without one),
    REP 117 values decoded as :func:`jaxnav.deploy.scan_readings` does."""
    out = np.full(len(scans.t), np.inf)
    for i in range(len(scans.t)):
        _, metres = scan_readings(*scans.fields(i))
        finite = metres[np.isfinite(metres)]
        if finite.size:
            out[i] = finite.min()
    return out


def _empty_world(bounds: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "segments": np.zeros((1, 0, 4)),
        "segment_mask": np.zeros((1, 0), bool),
        "circles": np.zeros((1, 0, 3)),
        "circle_mask": np.zeros((1, 0), bool),
        "bounds": np.asarray(bounds, float).reshape(1, 4),
        "boxes": np.zeros((1, 0, 4)),
        "box_mask": np.zeros((1, 0), bool),
    }


def _trajectory(
    pos: np.ndarray,
    theta: np.ndarray,
    vel: np.ndarray,
    lidar_min: np.ndarray,
    dt: float,
    radius: float,
    goal: np.ndarray,
) -> Trajectories:
    """One agent-episode (E = N = 1) from pos (T+1, 2), theta (T+1,), vel (T, 2),
    lidar_min (T,)."""
    t = len(vel)
    one = lambda x: np.asarray(x, float).reshape(1, -1, 1, *np.shape(x)[1:])
    lo, hi = pos.min(axis=0) - 1.0, pos.max(axis=0) + 1.0
    return Trajectories(
        dt=float(dt),
        pos=one(pos),
        theta=one(theta),
        vel=one(vel),
        active=np.ones((1, t, 1), bool),
        lidar_min=one(lidar_min),
        clearance=one(lidar_min - radius),
        agent_gap=np.full((1, t, 1), np.inf),
        ped_pos=np.zeros((1, t + 1, 0, 2)),
        ped_radius=np.zeros((1, 0)),
        ped_mask=np.zeros((1, 0), bool),
        success=np.ones((1, 1), bool),
        collision_kind=np.zeros((1, 1), int),
        steps=np.full((1, 1), t),
        start=pos[:1].reshape(1, 1, 2),
        goal=np.asarray(goal, float).reshape(1, 1, 2),
        radius=np.full((1, 1), radius),
        max_v=np.ones((1, 1)),
        world=_empty_world(np.concatenate([lo, hi])),
    )


def motion_trajectory(odom: Odometry, radius: float = DEFAULT_RADIUS) -> Trajectories:
    """The odometry as a trajectory: one step per message (see the module docstring)."""
    c, s = np.cos(odom.yaw[:-1]), np.sin(odom.yaw[:-1])
    vx, vy = odom.twist[:-1, 0], odom.twist[:-1, 1]
    vel = np.stack([c * vx - s * vy, s * vx + c * vy], -1)
    dt = float(np.mean(np.diff(odom.t))) if len(odom.t) > 1 else 0.0
    no_scan = np.full(len(vel), np.inf)
    return _trajectory(odom.pos, odom.yaw, vel, no_scan, dt, radius, odom.pos[-1])


def sensing_trajectory(scans: Scans, radius: float = DEFAULT_RADIUS) -> Trajectories:
    """The scans as a trajectory: one step per scan, only ``lidar_min`` and
    ``clearance`` meaningful."""
    nearest = scan_nearest(scans)
    n = len(nearest)
    dt = float(np.mean(np.diff(scans.t))) if n > 1 else 0.0
    zeros = np.zeros((n + 1, 2))
    return _trajectory(zeros, np.zeros(n + 1), np.zeros((n, 2)), nearest, dt, radius, zeros[0])


def astar_length(map_path: str | Path, start: np.ndarray, goal: np.ndarray, radius: float) -> float:
    """Shortest path (m) from ``start`` to ``goal`` on a ROS map for a disc of ``radius``,
    by the evaluation's A* (:func:`jaxnav.eval.shortest_path.shortest_path_length` on the
    map's blocked cells, unknown cells blocked); NaN when there is none."""
    from jaxnav.eval.shortest_path import clearance_field, shortest_path_length
    from jaxnav.scenarios.map_file import load_map
    from jaxnav.sim.grid import cells_to_boxes

    m = load_map(map_path)
    if abs(m.origin[2]) > 1e-9:
        raise ConfigError(
            "--map", f"{map_path}: origin yaw {m.origin[2]} rad: rotated maps are not supported"
        )
    ox, oy = m.origin[0], m.origin[1]
    w, h = m.size
    boxes = cells_to_boxes(m.blocked("obstacle"), m.resolution, (ox, oy))
    world = {
        "segments": np.zeros((0, 4)),
        "segment_mask": np.zeros((0,), bool),
        "circles": np.zeros((0, 3)),
        "circle_mask": np.zeros((0,), bool),
        "bounds": np.array([ox, oy, ox + w, oy + h]),
        "boxes": boxes,
        "box_mask": np.ones(len(boxes), bool),
    }
    field, origin = clearance_field(world, m.resolution, inflate=radius)
    length, _ = shortest_path_length(
        field < 0.0, origin, m.resolution, start, goal, clearance=field
    )
    return float(length)


def bag_metrics(
    odom: Odometry,
    scans: Scans | None,
    radius: float = DEFAULT_RADIUS,
    map_path: str | Path | None = None,
) -> dict[str, float]:
    """The evaluation's trajectory metrics of one bag.

    Returns:
        ``{"path_length" m, "sharp_turns_per_10m", "velocity_fluctuation" ratio,
        "near_miss_frames" scans, "near_miss_rate", "min_clearance" m, "min_range" m,
        "duration_s", "odom_messages", "scan_frames"}`` and, with ``map_path``,
        ``"astar_length"`` m and ``"path_ratio_astar"``. NaN where undefined (as in
        eval.json: e.g. sharp turns on paths under 1 m).
    """
    motion = motion_trajectory(odom, radius)
    first = lambda x: float(np.asarray(x)[0, 0])
    out = {
        "path_length": first(M.path_length(motion)),
        "sharp_turns_per_10m": first(M.sharp_turns_per_10m(motion)),
        "velocity_fluctuation": first(M.velocity_fluctuation(motion)),
        "duration_s": float(odom.t[-1] - odom.t[0]),
        "odom_messages": float(len(odom.t)),
    }
    if scans is not None:
        sensing = sensing_trajectory(scans, radius)
        out.update(
            near_miss_frames=first(M.near_miss_frames(sensing)),
            near_miss_rate=first(M.near_miss_rate(sensing)),
            min_clearance=first(M.min_clearance(sensing)),
            min_range=float(np.min(sensing.lidar_min)),
            scan_frames=float(len(scans.t)),
        )
    if map_path is not None:
        shortest = astar_length(map_path, odom.pos[0], odom.pos[-1], radius)
        motion.shortest = np.full((1, 1), shortest)
        out["astar_length"] = shortest
        out["path_ratio_astar"] = first(M.path_ratio_astar(motion))
    return {k: (v if math.isfinite(v) else math.nan) for k, v in out.items()}


UNITS = {
    "path_length": "m",
    "sharp_turns_per_10m": "per 10 m",
    "velocity_fluctuation": "std/mean speed",
    "near_miss_frames": f"scans < {M.NEAR_MISS_RANGE} m",
    "near_miss_rate": "fraction of scans",
    "min_clearance": "m (nearest return - radius)",
    "min_range": "m",
    "duration_s": "s",
    "odom_messages": "",
    "scan_frames": "",
    "astar_length": "m",
    "path_ratio_astar": "path / A*",
}
