"""A predictive dodge between a differential-drive policy and its robot.

The policy proposes a command ``(v, omega)``. Moving discs a tracker reports (position,
velocity, radius, in the robot frame) are assumed to keep their velocity. The proposal
is kept when, held for ``horizon`` s, it touches no disc (or reaches the goal first).
Otherwise the layer sends the first command of the cheapest two-part sequence (the
sampling MPC of :mod:`jaxnav.baselines.mpc`, here on what a robot can know: tracks
instead of the discs' future, the latest scan instead of the map):

* candidates: the proposal held, then every pair of grid commands (:data:`SPEEDS` x
  :data:`TURNS`), the first held ``switch`` s, the second for the rest of the horizon
  (442 in all);
* each rolled out through the robot's acceleration limits and arc integrator, its chords
  tested against each disc's straight track (swept, relative motion; the disc grown by
  ``pos_error + vel_error * t`` m at look-ahead t, the tracker's errors) and each lidar
  return (a return within :data:`~jaxnav.deploy.velocity_filter.POINT_IN_DISC` m of a
  tracked disc's edge is that disc, whose track describes it);
* cost (s, :func:`sequence_cost`): the arrival time if it reaches the goal before any
  contact; else, if free for the horizon, the horizon plus distance over ``max_v`` plus
  the turn towards the goal over ``max_w``, plus ``margin_weight`` s per m nearer than
  ``margin`` to a disc; a sequence that touches something costs 1000 s less its contact
  time; plus ``steady`` s per unit change of its first command from the current one and
  ``overlap_weight`` s per m of its deepest overlap with a disc.

Where no disc is tracked the proposal always stands: walls stay the policy's business
(the lidar returns only keep the replacements out of them), so in a static world the
layer changes nothing. The same function serves the robot (NumPy) and the evaluation
(jax.numpy): ``xp`` is either. With NumPy the held proposal is rolled out first and the
search runs only when it meets a disc (jax.numpy, vmapped, always searches).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxnav.deploy.observation import wrap_angle
from jaxnav.deploy.velocity_filter import off_discs

SPEEDS = (0.0, 0.5, 1.0)  # candidate speeds, fractions of max_v
TURNS = (-1.0, -0.5, -0.2, 0.0, 0.2, 0.5, 1.0)  # candidate turn rates, fractions of max_w
COLLIDED = 1000.0  # s: the cost of a sequence that touches something, less its contact time


@dataclasses.dataclass(frozen=True)
class DodgeSpec:
    """What the dodge checks (``dodge`` in policy.json; the eval's ``dodge=``)."""

    horizon: float = 3.0  # s looked ahead for discs
    switch: float = 1.0  # s the first command of a sequence is held
    margin: float = 0.05  # m from discs below which a sequence pays margin_weight
    margin_weight: float = 20.0  # s per m inside the margin
    # the tracker's errors: each disc is grown by pos_error + vel_error * t at look-ahead t
    pos_error: float = 0.0  # m
    vel_error: float = 0.0  # m/s
    # s per unit change of the first command from the current one (|dv| / max_v +
    # |d omega| / max_w): damps left/right flips between steps
    steady: float = 0.0
    # s per m of a touching sequence's deepest overlap with a disc: among sequences that
    # touch at the same step (all of them at step 1 once a noisy track puts a disc that
    # near) it picks the one that backs out; at 0, argmin's first, the proposal driving
    # in. 1 changes nothing with perfect tracks on stage4 (RESULTS round 22)
    overlap_weight: float = 1.0

    def __post_init__(self) -> None:
        for name in ("horizon", "switch"):
            if not getattr(self, name) > 0:
                raise ValueError(f"dodge.{name} must be > 0 s, got {getattr(self, name)}")
        if self.switch >= self.horizon:
            raise ValueError(f"dodge.switch must be < horizon, got {self.switch}")
        for name in (
            "margin",
            "margin_weight",
            "pos_error",
            "vel_error",
            "steady",
            "overlap_weight",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"dodge.{name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DodgeSpec:
        """A spec from policy.json's ``dodge`` mapping (ValueError naming a bad key)."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"dodge.{unknown[0]} is not a key (known: {sorted(known)})")
        values = {}
        for key, value in data.items():
            try:
                values[key] = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"dodge.{key} must be a number, got {value!r}") from None
        return cls(**values)


def parse_choice(text: str) -> DodgeSpec | None:
    """``off`` -> None, ``on`` -> the default spec, ``HORIZON[:SWITCH]`` (s) -> that
    spec; either of the last two may go on with :class:`DodgeSpec` fields as ``,KEY=VALUE``
    (``on,vel_error=0.1``). ValueError otherwise."""
    head, *fields = text.split(",")
    if head == "off" and not fields:
        return None
    pairs = [f.split("=", 1) for f in fields]
    if any(len(p) != 2 for p in pairs):
        raise ValueError(f"expected on, off or HORIZON[:SWITCH], then ,KEY=VALUE; got {text!r}")
    extra = dict(pairs)
    if head != "on":
        parts = head.split(":")
        try:
            values = [float(x) for x in parts]
        except ValueError:
            values = []
        if not 1 <= len(values) <= 2:
            raise ValueError(f"expected on, off or HORIZON[:SWITCH], got {text!r}")
        extra = {**dict(zip(("horizon", "switch"), values)), **extra}
    return DodgeSpec.from_dict(extra)


def sequences(steps: int, switch: int, xp=np):
    """(C, steps, 2) candidate commands as fractions ``(v / max_v, omega / max_w)``:
    every pair of grid commands, the first held ``switch`` steps, the second after."""
    grid = list(itertools.product(SPEEDS, TURNS))
    seqs = [[a] * switch + [b] * (steps - switch) for a, b in itertools.product(grid, grid)]
    return xp.asarray(np.asarray(seqs, np.float32))


def sequence_cost(
    first_arr,
    first_hit,
    closest,
    to_goal,
    theta,
    max_v,
    max_w,
    steps: int,
    dt: float,
    margin: float,
    margin_weight: float,
    xp=np,
):
    """The cost (s) of rolled-out sequences (...): ``first_arr`` the step of arrival before
    any contact and ``first_hit`` the first contact (1-based, inf for never), ``closest``
    the nearest approach to a disc (m), ``to_goal`` (..., 2) m and ``theta`` (...) rad the
    goal from and the heading at the end pose. Arrival time; else, free for the horizon,
    the horizon plus distance over ``max_v`` plus the turn to the goal over ``max_w``;
    each plus ``margin_weight`` s per m inside ``margin``; else :data:`COLLIDED` less the
    contact time."""
    turn = xp.abs(wrap_angle(xp.arctan2(to_goal[..., 1], to_goal[..., 0]) - theta))
    dist = xp.sqrt(xp.sum(to_goal**2, -1))
    penalty = margin_weight * xp.maximum(margin - closest, 0.0)
    free = steps * dt + dist / xp.maximum(max_v, 1e-6) + turn / xp.maximum(max_w, 1e-6)
    return xp.where(
        xp.isfinite(first_arr),
        first_arr * dt + penalty,
        xp.where(xp.isfinite(first_hit), COLLIDED - first_hit * dt, free + penalty),
    )


def _segment_distance(p, a, b, xp):
    """Distance (...) from points ``p`` to segments ``a``-``b`` (..., 2)."""
    ab = b - a
    t = xp.sum((p - a) * ab, axis=-1) / xp.maximum(xp.sum(ab * ab, axis=-1), 1e-12)
    q = a + xp.clip(t, 0.0, 1.0)[..., None] * ab
    return xp.sqrt(xp.sum((p - q) ** 2, axis=-1))


def _rollout(
    cmd, vel, goal, points, static, discs, disc_valid, radius, limits, tolerance, grow, xp
):
    """Roll the command sequences ``cmd`` (N, C, H, 2) from the origin, heading +x at
    the current command ``vel``, each disc grown by ``grow = (m, m/s)`` as
    ``m + m/s * t`` at look-ahead t (the tracker's errors). Returns, each (N, C): the
    first step (1-based, inf for never) each touches a disc, touches a static return,
    and reaches the goal before any contact; the closest approach to a disc up to the
    arrival (m); and the end poses (N, C, 2) and (N, C)."""
    _, _, acc_v, acc_w, dt = limits
    n, c, steps = cmd.shape[:3]
    dtype = cmd.dtype
    step_limit = xp.stack([xp.asarray(acc_v * dt), xp.asarray(acc_w * dt)]).astype(dtype)
    pos = xp.zeros((n, c, 2), dtype)
    theta = xp.zeros((n, c), dtype)
    v = xp.broadcast_to(vel[:, None], (n, c, 2))
    inf = xp.full((n, c), xp.inf, dtype)
    first_disc, first_wall, first_arr, closest = inf, inf, inf, inf
    r = radius[:, None, None]
    for k in range(steps):
        v = v + xp.clip(cmd[:, :, k] - v, -step_limit, step_limit)
        half = 0.5 * v[..., 1] * dt
        chord = v[..., 0] * dt * xp.sinc(half / np.pi)
        mid = theta + half
        p1 = pos + chord[..., None] * xp.stack([xp.cos(mid), xp.sin(mid)], -1)
        theta = theta + v[..., 1] * dt
        t = (k + 1) * 1.0
        # discs: the chord against each disc's straight track over the same step
        q0 = discs[:, None, :, :2] + k * dt * discs[:, None, :, 2:4]
        q1 = q0 + dt * discs[:, None, :, 2:4]
        rel0, rel1 = pos[:, :, None] - q0, p1[:, :, None] - q1  # (N, C, K, 2)
        grown = discs[:, None, :, 4] + grow[0] + grow[1] * (k + 1) * dt
        gap = _segment_distance(xp.zeros_like(rel0), rel0, rel1, xp) - grown - r
        gap = xp.min(xp.where(disc_valid[:, None], gap, xp.inf), axis=-1)  # (N, C)
        wall = _segment_distance(points[:, None], pos[:, :, None], p1[:, :, None], xp) - r
        wall = xp.min(xp.where(static[:, None], wall, xp.inf), axis=-1)
        arrive = _segment_distance(goal[:, None], pos, p1, xp) <= tolerance
        first_disc = xp.where((gap < 0) & ~xp.isfinite(first_disc), t, first_disc)
        first_wall = xp.where((wall < 0) & ~xp.isfinite(first_wall), t, first_wall)
        hit = xp.minimum(first_disc, first_wall)
        first_arr = xp.where(arrive & ~xp.isfinite(first_arr) & (hit > t), t, first_arr)
        before_arrival = ~xp.isfinite(first_arr) | (first_arr >= t)
        closest = xp.where(before_arrival, xp.minimum(closest, gap), closest)
        pos = p1

    return first_disc, first_wall, first_arr, closest, pos, theta


def dodge(
    proposal,
    vel,
    goal,
    points,
    point_valid,
    discs,
    disc_valid,
    radius,
    max_v,
    limits: tuple[float, float, float, float, float],
    tolerance: float,
    spec: DodgeSpec,
    xp=np,
):
    """The command to send, and whether the layer replaced the proposal.

    Args:
        proposal: (N, 2) the policy's command ``(v, omega)`` (m/s, rad/s).
        vel: (N, 2) the current command (what the acceleration limit starts from).
        goal: (N, 2) the goal in the robot frame (m).
        points: (N, B, 2) lidar returns in the robot frame (m); point_valid (N, B) bool.
        discs: (N, K, 5) tracked discs in the robot frame: x, y (m), vx, vy (m/s, their
            own velocity, not relative), radius (m); disc_valid (N, K) bool.
        radius, max_v: (N,) the robot's radius (m) and top speed (m/s).
        limits: ``(min_v, max_w, max_acc_v, max_acc_w, dt)`` (m/s, rad/s, m/s^2,
            rad/s^2, s); ``dt`` a Python float (it sets the number of steps).
        tolerance: goal tolerance (m).
        spec: what to check.

    Returns:
        command (N, 2) and replaced (N,) bool.
    """
    min_v, max_w, _, _, dt = limits
    # whole steps covering each time (a horizon of 0.5 s at dt 0.2 s checks 3 steps)
    steps = max(math.ceil(spec.horizon / dt - 1e-6), 2)
    switch = min(max(math.ceil(spec.switch / dt - 1e-6), 1), steps - 1)
    n = proposal.shape[0]
    grid = (
        sequences(steps, switch, xp)[None]
        * xp.stack([max_v, xp.full(max_v.shape, max_w, max_v.dtype)], -1)[:, None, None]
    )
    grid = xp.stack([xp.clip(grid[..., 0], min_v, max_v[:, None, None]), grid[..., 1]], -1)
    held = xp.broadcast_to(proposal[:, None, None], (n, 1, steps, 2))

    static = off_discs(points, point_valid, discs[..., :2], discs[..., 4], disc_valid, xp)

    def roll(cmd):
        return _rollout(
            cmd,
            vel,
            goal,
            points,
            static,
            discs,
            disc_valid,
            radius,
            limits,
            tolerance,
            (spec.pos_error, spec.vel_error),
            xp,
        )

    if xp is np:  # on the robot: search only when the held proposal meets a disc
        first_disc, _, first_arr, _, _, _ = roll(held)
        if np.all(np.isfinite(first_arr[:, 0]) | ~np.isfinite(first_disc[:, 0])):
            return proposal, np.zeros(n, bool)
    cmd = xp.concatenate([held, grid], axis=1)  # (N, C, H, 2)
    first_disc, first_wall, first_arr, closest, pos, theta = roll(cmd)
    first_hit = xp.minimum(first_disc, first_wall)
    to_goal = goal[:, None] - pos
    cost = sequence_cost(
        first_arr,
        first_hit,
        closest,
        to_goal,
        theta,
        max_v[:, None],
        max_w,
        steps,
        dt,
        spec.margin,
        spec.margin_weight,
        xp,
    )
    if spec.steady:
        change = xp.abs(cmd[:, :, 0] - vel[:, None])  # (N, C, 2)
        cost = cost + spec.steady * (change[..., 0] / max_v[:, None] + change[..., 1] / max_w)
    if spec.overlap_weight:
        touches = xp.isfinite(first_disc) & ~xp.isfinite(first_arr)
        cost = cost + xp.where(touches, spec.overlap_weight * xp.maximum(-closest, 0.0), 0.0)
    best = xp.argmin(cost, axis=1)  # (N,)
    chosen = xp.take_along_axis(cmd[:, :, 0], best[:, None, None], axis=1)[:, 0]
    # the proposal stands if it arrives first or meets no disc
    keep = xp.isfinite(first_arr[:, 0]) | ~xp.isfinite(first_disc[:, 0])
    out = xp.where(keep[:, None], proposal, chosen)
    return out, ~keep
