"""Field failures into the failure bank: near misses and collisions found in a bag, and
the scans and odometry of the last second before each, as fragile states.

A fragile state is a one-robot case in the format of :mod:`jaxnav.eval.failures`
(``failures.npz``, read by ``env.scenario.failure_bank`` and the replay tools): the robot
at its odometry pose with its measured velocity, and a world rebuilt from the scan it saw
there. Each scan becomes wall segments: consecutive valid returns closer than
``link`` m join into chains, each chain is simplified (Douglas-Peucker, ``tolerance``
m), a lone return becomes a short segment across its ray; when there are more segments
than the training env pads to, the ones nearest the robot are kept (the near miss is
what matters). The robot's goal is the bag's last goal before the state, else its last
odometry position. The episode keys are zero: these cases come from the field, not from
a simulator seed, so they are reset from, not replayed bit for bit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxnav.bag.metrics import DEFAULT_RADIUS, scan_nearest
from jaxnav.bag.reader import Odometry, Poses, Scans, latest_before
from jaxnav.config import EnvConfig
from jaxnav.deploy.observation import scan_readings
from jaxnav.deploy.runner import velocity_from_twist
from jaxnav.eval.failures import FailureGroup, save_failures
from jaxnav.eval.metrics import NEAR_MISS_RANGE

LINK = 0.15  # m, the widest gap between neighbouring returns of one surface
TOLERANCE = 0.02  # m, how far a simplified wall may stray from the returns
LONE = 0.05  # m, the length of the segment standing for a lone return
WINDOW = 1.0  # s before an event whose frames are kept
EPS = 1e-6  # s: stamps are whole nanoseconds, so a scan exactly WINDOW before stays in


@dataclasses.dataclass(frozen=True)
class Event:
    """A run of consecutive scans with the nearest return under ``NEAR_MISS_RANGE``.

    ``first``, ``last``: scan indices; ``t``: time of the first (s); ``nearest``: the
    least return in the run (m); ``kind``: ``"collision"`` when it is under the robot's
    radius (the disc touches), else ``"near_miss"``."""

    first: int
    last: int
    t: float
    nearest: float
    kind: str


def find_events(scans: Scans, radius: float = DEFAULT_RADIUS) -> list[Event]:
    """The near misses and collisions of a bag's scans, in time order."""
    nearest = scan_nearest(scans)
    close = nearest < NEAR_MISS_RANGE
    events, i = [], 0
    while i < len(close):
        if close[i]:
            j = i
            while j + 1 < len(close) and close[j + 1]:
                j += 1
            least = float(nearest[i : j + 1].min())
            kind = "collision" if least < radius else "near_miss"
            events.append(Event(i, j, float(scans.t[i]), least, kind))
            i = j + 1
        else:
            i += 1
    return events


def _simplify(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Douglas-Peucker: the vertices (V, 2) of the polyline ``points`` (P, 2) kept."""
    if len(points) <= 2:
        return points
    a, b = points[0], points[-1]
    d = b - a
    n = math.hypot(*d)
    rel = points - a
    dist = np.abs(d[0] * rel[:, 1] - d[1] * rel[:, 0]) / n if n > 0 else np.hypot(*rel.T)
    k = int(np.argmax(dist))
    if dist[k] <= tolerance:
        return np.stack([a, b])
    left = _simplify(points[: k + 1], tolerance)
    return np.concatenate([left[:-1], _simplify(points[k:], tolerance)])


def scan_segments(
    pose: tuple[float, float, float],
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    link: float = LINK,
    tolerance: float = TOLERANCE,
) -> np.ndarray:
    """(S, 4) world-frame wall segments ``x0, y0, x1, y1`` (m) rebuilt from one scan
    taken at ``pose`` (x m, y m, yaw rad; the scan measured from the robot centre)."""
    ang, metres = scan_readings(ranges, angle_min, angle_increment, range_min, range_max)
    x, y, yaw = pose
    ok = np.isfinite(metres)
    a, r = ang[ok] + yaw, metres[ok]
    pts = np.stack([x + r * np.cos(a), y + r * np.sin(a)], -1)
    if len(pts) == 0:
        return np.zeros((0, 4))
    breaks = np.flatnonzero(np.hypot(*np.diff(pts, axis=0).T) > link) + 1
    chains = np.split(np.arange(len(pts)), breaks)
    full = abs(angle_increment) * len(ranges) >= 2 * math.pi - 1e-6
    if full and len(chains) > 1 and np.hypot(*(pts[0] - pts[-1])) <= link:
        chains = [np.concatenate([chains[-1], chains[0]]), *chains[1:-1]]  # wraps around
    segs = []
    for c in chains:
        if len(c) == 1:  # a lone return: a short wall across its ray
            (px, py), t = pts[c[0]], a[c[0]] + math.pi / 2
            h = LONE / 2
            segs.append(
                (
                    px - h * math.cos(t),
                    py - h * math.sin(t),
                    px + h * math.cos(t),
                    py + h * math.sin(t),
                )
            )
            continue
        v = _simplify(pts[c], tolerance)
        segs.extend(np.concatenate([v[:-1], v[1:]], axis=1).tolist())
    return np.asarray(segs, float).reshape(-1, 4)


def _point_segment_distance(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    d = segs[:, 2:] - segs[:, :2]
    den = np.maximum((d * d).sum(-1), 1e-18)
    u = np.clip(((p - segs[:, :2]) * d).sum(-1) / den, 0.0, 1.0)
    return np.hypot(*(segs[:, :2] + u[:, None] * d - p).T)


def fragile_states(
    scans: Scans,
    odom: Odometry,
    goals: Poses | None,
    env: EnvConfig,
    radius: float = DEFAULT_RADIUS,
    window: float = WINDOW,
    name: str = "bag",
) -> tuple[FailureGroup | None, list[Event], list[int]]:
    """The fragile states of a bag's events as one :class:`FailureGroup`.

    Each scan within ``window`` s before an event's first scan, that scan included, is
    one case (a scan in the window of two events counts once); its pose and velocity
    are the last odometry message at or before it, its top speed ``env``'s robot's. The
    worlds are padded to ``env``'s
    sizes (``max_segments`` walls, no pillars, boxes or pedestrians) so that a training
    env with that config takes the file as its failure bank.

    Returns:
        (the group, None when there is no event; the events; the scan index of each
        case).
    """
    import jax

    from jaxnav.scenarios.common import make_agents
    from jaxnav.sim.types import Pedestrians, World

    events = find_events(scans, radius)
    frames = sorted(
        {
            i
            for e in events
            for i in np.flatnonzero((scans.t >= e.t - window - EPS) & (scans.t <= e.t))
        }
    )
    frames = [i for i in frames if latest_before(odom.t, scans.t[i]) >= 0]
    if not frames:
        return None, events, []
    sc = env.scenario
    s_max, c_max, k_max, m_max = sc.max_segments, sc.max_circles, sc.max_boxes, sc.max_pedestrians
    f = len(frames)
    segments, seg_mask = np.zeros((f, s_max, 4), np.float32), np.zeros((f, s_max), bool)
    pos, theta, vel, goal = (
        np.zeros((f, 1, 2)),
        np.zeros((f, 1)),
        np.zeros((f, 1, 2)),
        np.zeros((f, 1, 2)),
    )
    bounds = np.zeros((f, 4), np.float32)
    from jaxnav.sim.dynamics import ROBOT_PRESETS

    preset = ROBOT_PRESETS[env.dynamics]
    # the top speed the observation carries: the training robot's, not the field run's
    max_v = (env.robot.max_v or preset.max_v)[1]
    for row, i in enumerate(frames):
        k = int(latest_before(odom.t, scans.t[i]))
        pose = (float(odom.pos[k, 0]), float(odom.pos[k, 1]), float(odom.yaw[k]))
        segs = scan_segments(pose, *scans.fields(i))
        if len(segs) > s_max:  # keep the walls nearest the robot
            segs = segs[np.argsort(_point_segment_distance(np.asarray(pose[:2]), segs))[:s_max]]
        segments[row, : len(segs)], seg_mask[row, : len(segs)] = segs, True
        pos[row, 0], theta[row, 0] = pose[:2], pose[2]
        vel[row, 0] = velocity_from_twist(preset.kind, *odom.twist[k])
        g = -1 if goals is None else int(latest_before(goals.t, scans.t[i]))
        goal[row, 0] = goals.xy[g] if g >= 0 else odom.pos[-1]
        reach = float(scans.range_max[i]) + 1.0  # arena bounds beyond every return
        bounds[row] = (pose[0] - reach, pose[1] - reach, pose[0] + reach, pose[1] + reach)
    f32 = lambda x: np.asarray(x, np.float32)
    world = World(
        segments=segments,
        segment_mask=seg_mask,
        circles=np.zeros((f, c_max, 3), np.float32),
        circle_mask=np.zeros((f, c_max), bool),
        bounds=bounds,
        boxes=np.zeros((f, k_max, 4), np.float32),
        box_mask=np.zeros((f, k_max), bool),
        grid=np.full((f,), -1, np.int32),
        entry=np.full((f,), -1, np.int32),  # from no world mixture entry
    )
    # the scenarios' own constructor (every Agents field, present robots), with the
    # recorded velocity: one fragile state per frame
    agents = jax.vmap(make_agents)(
        f32(pos),
        f32(theta),
        f32(goal),
        np.full((f, 1), radius, np.float32),
        np.full((f, 1), max_v, np.float32),
    )
    agents = jax.tree_util.tree_map(np.asarray, agents.replace(vel=f32(vel)))
    peds = Pedestrians(
        pos=np.zeros((f, m_max, 2), np.float32),
        vel=np.zeros((f, m_max, 2), np.float32),
        radius=np.zeros((f, m_max), np.float32),
        mask=np.zeros((f, m_max), bool),
        waypoints=np.zeros((f, m_max, 0, 2), np.float32),
        wp_index=np.zeros((f, m_max), np.int32),
        speed=np.zeros((f, m_max), np.float32),
    )
    env1 = dataclasses.replace(env, num_agents=1)
    group = FailureGroup(
        suite=f"bag:{name}",
        version=1,
        env=env1,
        controller=np.asarray(["field"] * f),
        episode=np.asarray(frames, np.int64),
        keys=np.zeros((f, 2), np.uint32),
        initial=(world, agents, peds),
        batch=f,
    )
    return group, events, frames


def write_fragile_states(path, group: FailureGroup) -> None:
    """Write one group as ``failures.npz`` (see :func:`jaxnav.eval.failures.save_failures`)."""
    save_failures(path, [group])
