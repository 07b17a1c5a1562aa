"""How well could any controller do? A sound upper bound on success among moving obstacles.

A suite whose pedestrians ignore the robot (``pedestrian_motion`` ``constant``,
``waypoints`` or ``replay``: they bounce off the static map only) fixes their tracks
before the robot moves, so whether *some* controller could reach the goal in time is a
question about the map, the tracks and the robot's limits alone. This module answers
it from above: an episode it calls infeasible is lost by **every** controller whose
speed never exceeds ``max_v`` (and, for a forward-only diff drive, whose turn rate never
exceeds ``max_w``), with any sensing, knowing the future; so the fraction it calls
feasible bounds the success any policy can reach on those worlds. It says nothing about
how to reach the bound.

The reasoning is a reachable set on a grid, over-approximated so that no point a robot
could occupy is ever dropped:

* ``R_0`` is the cell holding the start. After k steps a robot is within ``v * i * dt``
  of where it was i steps earlier, so ``R_k`` lies in the intersection over
  ``i = 1..window`` of ``R_{k-i}`` dilated by ``v * i * dt``. A cell joins a dilation if
  its centre is within ``v * i * dt + h * sqrt(2)`` of a centre in ``R_{k-i}`` (h the
  cell size: two points of two cells are at most half a diagonal from their centres).
  The long steps keep the set's growth close to ``v`` (one cell per step alone would
  be ``h`` per step too fast); the one-step term keeps it out of walls.
* A cell leaves ``R_k`` only if *all* of it collides after step k: its centre's
  clearance from the static map (inflated by the robot's radius) is below
  ``-h / sqrt(2)``, or a pedestrian's disc (plus the robot's radius) covers it.
  Collisions between the step's ends (the simulator's swept test) are ignored, which
  keeps the bound an upper one.
* Step k can arrive if a cell of ``R_{k-1}`` lies within ``tolerance + v * dt + h /
  sqrt(2)`` of the goal (the simulator counts an arrival anywhere along the step).
* A differential-drive robot that cannot reverse (``min_v >= 0``) turns at most
  ``max_w``: its heading after s seconds is within ``max_w * s`` of the start's, so its
  displacement from the start along any direction a off that heading is at most
  ``v * integral_0^t max(cos(max(a - max_w * s, 0)), 0) ds`` (:func:`heading_reach`).
  Every set is cut to those half-planes (72 directions): what lies behind the robot
  is up to ``v * (pi - 1) / max_w`` nearer the start than a holonomic robot could go
  (0.17 m for a burger), the turn it must make first.
  With ``heading=None`` the robot is taken as holonomic.

An episode is **feasible** if some step up to the time limit can arrive; otherwise it is
*trapped* (the set emptied: every way collides) or *too far* (the time ran out first).
Other robots are not obstacles here (they could give way), which only loosens the bound.

Cost: one Euclidean distance transform per step (scipy), on the box around the set
grown by the longest dilation: about 0.08 s for a stage4 episode (4 x 4 m at 2 cm, 273
steps) and 1 s for a replay one (8 x 8 m, 546 steps) on a shared 2-core CPU.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxnav.eval.trajectory import Trajectories

# Pedestrian models whose tracks do not depend on the robots (see jaxnav.sim.pedestrians).
NON_REACTIVE = ("constant", "waypoints", "replay")
# directions (rad, off the start heading) of the half-planes a diff-drive set is cut to
_DIRECTIONS = np.linspace(-np.pi, np.pi, 72, endpoint=False)


@dataclasses.dataclass(frozen=True)
class Ceiling:
    """Per-agent verdicts of :func:`success_ceiling`.

    Attributes:
        arrival: (E, N) int, the earliest step any controller could arrive (a lower
            bound on the true earliest), -1 where none can.
        trapped: (E, N) int, the step after which every way has collided, -1 where
            some way survives (an infeasible agent that is not trapped runs out of time).
        max_v: (E, N) top speed the bound assumed (m/s).
        max_w: the top turn rate of a forward-only diff drive it assumed (rad/s), None
            for a holonomic robot.
    """

    arrival: np.ndarray
    trapped: np.ndarray
    max_v: np.ndarray
    max_w: float | None = None

    @property
    def feasible(self) -> np.ndarray:
        """(E, N) bool, some controller might arrive."""
        return self.arrival >= 0

    @property
    def too_far(self) -> np.ndarray:
        """(E, N) bool, infeasible without being trapped: the time limit runs out first."""
        return (self.arrival < 0) & (self.trapped < 0)

    @property
    def rate(self) -> float:
        """The bound on success: the fraction of agents some controller might bring
        home."""
        return float(np.mean(self.feasible))


def heading_reach(angle: np.ndarray, t: float, max_v: float, max_w: float) -> np.ndarray:
    """The farthest (m) a forward-only diff-drive robot (speed <= ``max_v``, turn rate <=
    ``max_w``) can be from its start after ``t`` s along directions ``angle`` (rad, off
    its starting heading): ``max_v * integral_0^t max(cos(max(|angle| - max_w s, 0)), 0)
    ds``, in closed form. Sound for any speed and turn profile (acceleration limits
    only shrink it)."""
    a = np.abs((np.asarray(angle, float) + np.pi) % (2 * np.pi) - np.pi)  # [0, pi]
    if not np.isfinite(max_w):
        return np.full_like(a, max_v * t)
    facing = a / max_w  # s until the heading can point along the direction
    s1 = np.clip((a - np.pi / 2) / max_w, 0.0, t)  # before it, the direction is behind
    s2 = np.minimum(t, facing)
    turning = (np.sin(a - max_w * s1) - np.sin(a - max_w * s2)) / max_w
    return max_v * (np.where(s2 > s1, turning, 0.0) + np.maximum(t - facing, 0.0))


def reachable_arrival(
    world: dict[str, np.ndarray],
    start: np.ndarray,
    goal: np.ndarray,
    radius: float,
    max_v: float,
    dt: float,
    tolerance: float,
    ped_pos: np.ndarray,
    ped_radius: np.ndarray,
    ped_mask: np.ndarray,
    resolution: float = 0.02,
    window: int = 8,
    sets: list | None = None,
    heading: float | None = None,
    max_w: float = np.inf,
) -> tuple[int, int]:
    """The earliest step one robot could arrive, by the reachable-set bound above.

    Args:
        world: one episode's static map (as :func:`jaxnav.eval.rollout.static_world`
            gives it, no episode axis).
        start, goal: (2,) m. radius: robot radius (m). max_v: top speed (m/s).
        dt: s per step. tolerance: arrival distance (m).
        ped_pos: (T+1, M, 2) pedestrian centres at the start and after each step (T
            steps: the time limit). ped_radius, ped_mask: (M,).
        resolution: grid cell size h (m). Smaller is tighter and slower.
        window: the longest dilation, in steps (see the module docstring).
        sets: if a list, each step's reachable cells ``(ny, nx)`` bool are appended
            (index k: after step k), with the grid's origin and h first as a tuple; the
            steps then go on past the earliest arrival, to the time limit (pictures).
        heading, max_w: a forward-only diff-drive robot's starting heading (rad) and
            top turn rate (rad/s): the sets are cut to what its turns allow
            (:func:`heading_reach`). None: holonomic (or one that reverses).

    Returns:
        ``(arrival, trapped)``: the earliest step that can arrive (-1: none within T) and
        the step at which every way has collided (-1: never).
    """
    from scipy.ndimage import distance_transform_edt

    from jaxnav.eval.shortest_path import _cell_centres, clearance_field

    h = float(resolution)
    half = h / np.sqrt(2.0)
    field, origin = clearance_field(world, h, inflate=radius)
    static_free = field >= -half  # the cell may hold a collision-free centre
    ny, nx = static_free.shape
    gx, gy = np.meshgrid(_cell_centres(nx, origin[0], h), _cell_centres(ny, origin[1], h))
    ix = int(np.clip(np.floor((start[0] - origin[0]) / h), 0, nx - 1))
    iy = int(np.clip(np.floor((start[1] - origin[1]) / h), 0, ny - 1))
    reach = np.zeros((ny, nx), bool)
    reach[iy, ix] = True
    goal_dist = np.hypot(gx - goal[0], gy - goal[1])
    arrive_within = tolerance + max_v * dt + half
    peds = np.asarray(ped_pos)[:, np.asarray(ped_mask, bool)]  # (T+1, M', 2)
    reach_r = np.asarray(ped_radius)[np.asarray(ped_mask, bool)] + radius  # (M',)
    if sets is not None:
        sets.append((origin, h))
        sets.append(reach.copy())
    # Every dilation reaches at most `most` cells, so each step is computed on the box
    # around the set grown by that much (its distances are exact there: the box holds
    # every cell of the set) and the rest of the grid is left alone.
    most = int(np.ceil((max_v * window * dt + 2 * half) / h)) + 1
    history: list[tuple] = []  # (box, distance in cells to R_{k-i}) for i = 1, 2, ...
    arrival = -1
    if heading is not None:  # the half-planes' normals, and the cells known inside them
        ux, uy = np.cos(heading + _DIRECTIONS), np.sin(heading + _DIRECTIONS)
        turned = np.zeros((ny, nx), bool)
    for k in range(1, peds.shape[0]):
        if arrival < 0 and np.any(goal_dist[reach] <= arrive_within):
            arrival = k
            if sets is None:
                return k, -1
        ys, xs = np.nonzero(reach)
        box = (
            max(ys.min() - most, 0),
            min(ys.max() + most + 1, ny),
            max(xs.min() - most, 0),
            min(xs.max() + most + 1, nx),
        )
        y0, y1, x0, x1 = box
        history.insert(0, (box, distance_transform_edt(~reach[y0:y1, x0:x1])))
        del history[window:]
        nxt = static_free[y0:y1, x0:x1].copy()
        for i, ((a0, a1, b0, b1), dist) in enumerate(history, start=1):
            near = np.zeros_like(nxt)  # outside an older box: farther than any dilation
            oy0, oy1, ox0, ox1 = max(y0, a0), min(y1, a1), max(x0, b0), min(x1, b1)
            if oy0 < oy1 and ox0 < ox1:
                near[oy0 - y0 : oy1 - y0, ox0 - x0 : ox1 - x0] = (
                    dist[oy0 - a0 : oy1 - a0, ox0 - b0 : ox1 - b0]
                    <= (max_v * i * dt + 2 * half) / h
                )
            nxt &= near
        cx, cy = gx[y0:y1, x0:x1], gy[y0:y1, x0:x1]
        if heading is not None:  # a cell stays if some point of it is within every bound
            # The bounds only grow with time, so a cell once inside stays inside: only
            # the candidates not yet known to be are tested.
            inside = turned[y0:y1, x0:x1]  # a view: marking it marks `turned`
            iy, ix = np.nonzero(nxt & ~inside)
            # a point of a cell projects at most half a diagonal beyond its centre
            far = heading_reach(_DIRECTIONS, k * dt, max_v, max_w) + half
            along = np.outer(cx[iy, ix] - start[0], ux) + np.outer(cy[iy, ix] - start[1], uy)
            ok = np.all(along <= far, axis=-1)
            inside[iy[ok], ix[ok]] = True
            nxt[iy[~ok], ix[~ok]] = False
        for (px, py), r in zip(peds[k], reach_r):
            nxt &= np.hypot(cx - px, cy - py) + half >= r
        reach = np.zeros_like(reach)
        reach[y0:y1, x0:x1] = nxt
        if sets is not None:
            sets.append(reach.copy())
        if not reach.any():
            return (arrival, -1) if arrival >= 0 else (-1, k)
    return arrival, -1


def turn_limit(cfg) -> float | None:
    """The top turn rate (rad/s) that :func:`reachable_arrival` may use for the robots of
    env config ``cfg``: a forward-only diff drive's ``max_w``; None for a holonomic
    robot or one that reverses (no heading cut)."""
    from jaxnav.sim.dynamics import robot_limits

    limits = robot_limits(cfg.dynamics, cfg.robot)
    forward_only = limits.kind == "diff" and limits.min_v >= 0
    return float(limits.max_w) if forward_only else None


def episode_arrival(
    traj: Trajectories,
    e: int,
    n: int = 0,
    resolution: float = 0.02,
    window: int = 8,
    max_v: float | None = None,
    max_w: float | None = None,
    sets: list | None = None,
) -> tuple[int, int]:
    """:func:`reachable_arrival` for agent ``n`` of recorded episode ``e`` (``max_v``:
    instead of its own top speed; ``max_w``: a forward-only diff drive's turn rate from
    its recorded starting heading, None: holonomic)."""
    return reachable_arrival(
        {k: v[e] for k, v in traj.world.items()},
        traj.start[e, n],
        traj.goal[e, n],
        float(traj.radius[e, n]),
        float(traj.max_v[e, n] if max_v is None else max_v),
        traj.dt,
        traj.goal_tolerance,
        traj.ped_pos[e],
        traj.ped_radius[e],
        traj.ped_mask[e],
        resolution,
        window,
        sets=sets,
        heading=None if max_w is None else float(traj.theta[e, 0, n]),
        max_w=np.inf if max_w is None else max_w,
    )


def success_ceiling(
    traj: Trajectories,
    resolution: float = 0.02,
    window: int = 8,
    max_v: float | None = None,
    max_w: float | None = None,
) -> Ceiling:
    """The bound for every agent of recorded episodes (any controller's: only the map,
    the starts and their headings, goals and radii, the pedestrian tracks and the time
    limit are read).

    The caller vouches that the pedestrians did not react to the robots
    (:data:`NON_REACTIVE`); with a reacting crowd the tracks would be the recorded
    controller's, not fixed. ``max_v``: assume this top speed (m/s) instead of each
    agent's own. ``max_w``: the robots are forward-only diff drives with this top turn
    rate (rad/s; :func:`turn_limit` of the env config), None: holonomic.
    """
    e_count, _, n_count, _ = traj.pos.shape
    arrival = np.full((e_count, n_count), -1, int)
    trapped = np.full((e_count, n_count), -1, int)
    for e in range(e_count):
        for n in range(n_count):
            arrival[e, n], trapped[e, n] = episode_arrival(
                traj, e, n, resolution, window, max_v, max_w
            )
    speeds = np.asarray(traj.max_v, float) if max_v is None else np.full((e_count, n_count), max_v)
    return Ceiling(arrival, trapped, speeds, max_w)


__all__ = [
    "NON_REACTIVE",
    "Ceiling",
    "episode_arrival",
    "heading_reach",
    "reachable_arrival",
    "success_ceiling",
    "turn_limit",
]
