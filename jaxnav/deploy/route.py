"""A global plan followed by a learned policy: the carrot it steers to.

A reactive lidar policy reaches goals it can see, but a goal in the next room has a
wall in front of it, and the policy parks at that wall (the generalist's corridor and
stage3 timeouts, benchmarks/RESULTS.md). A robot's navigation stack has a map and a
global planner (Nav2, move_base); the learned policy is then its local planner. It is
given, as its goal, a point of the plan some way ahead, the carrot of pure pursuit
(Coulter 1992), and keeps its own obstacle avoidance.

The carrot, from the plan's points (P, 2) and the robot's current scan: of the plan's
points within ``lookahead`` m of the robot and clear, the one farthest along the plan.
A point is clear when the robot's disc, grown by a margin (beams sample a wall end
seen edge-on only every beam spacing), could drive straight to it without touching a
return of the scan, and the beams that bracket its bearing read at least its distance.
The margin is smaller than the planner's inflation (by default half of it): the plan
passes obstacles at the planner's margin, and a test as strict as the plan fails the
plan's own points past a pillar whenever the scan reads a little short. The carrot then
falls back to the plan's point beside the robot, whose bearing swings from step to
step, and the robot turns into the pillar (RESULTS round 19).
A beam at max range counts as a return there, so the lookahead should stay below the
lidar's range. With none clear (a wall beside the start, a corner), the farthest point whose
line alone is free is taken, and failing that the plan's nearest point.

The policy is told the carrot's bearing and, as its distance, the way left to the goal
through the carrot (the distance to the carrot plus the plan's length beyond it): a far
goal in the carrot's direction, as in training (goals start at least 1.5 m away there;
a goal a lookahead away beside a wall is one the policy never learned to approach). The
plan ends at the goal, so once the goal is within reach and clear the policy sees its
real goal. The rule keeps no state: the same scan and pose give the same carrot,
on the robot and in evaluation.

Two options, off by default (RESULTS round 19): a diff-drive robot may turn in place
to a carrot far off its heading (``RouteSpec.rotate``, :func:`rotate_in_place`), and
the plan's points short of the carrot may be required to lie near the straight way to
it (``RouteSpec.deviation``), a check on the plan alone, for wall ends the scan sees
edge-on.

One implementation for NumPy (the robot side, :class:`jaxnav.deploy.PolicyRunner`) and
jax.numpy (the evaluation, :func:`jaxnav.eval.controller.routed`): ``xp``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxnav.deploy.observation import wrap_angle
from jaxnav.deploy.open_space import OpenSpaceSpec


@dataclasses.dataclass(frozen=True)
class RouteSpec:
    """How a plan is made (evaluation) and followed (everywhere).

    Attributes:
        lookahead: the farthest the carrot may be from the robot (m).
        inflate: the margin (m) evaluation's planner keeps beyond the robot's radius
            (:mod:`jaxnav.eval.plans`; where no path keeps it, a narrow door, the plan
            keeps the radius alone), as a costmap's inflation does.
        clear: the margin (m) beyond the robot's radius that the way to the carrot keeps
            from the scan's returns; None: half of ``inflate`` (:attr:`scan_margin`).
            Keep it below the planner's margin: a plan passing a pillar at exactly this
            margin fails the test under a scan that reads 3% short or 0.05 rad off (RESULTS
            round 19: turtlebot3-world with every fault at once, 0.81 at 0.2 m, 0.965 at
            0.1 m).
        spacing: the longest step between the plan's points (m).
        rotate: a diff-drive robot with continuous actions whose carrot lies more than
            this many degrees off its heading turns in place towards it
            (:func:`rotate_in_place`; :func:`turns_in_place`); inf: never
            (round 19: 60 and 90 degrees cost the shipped generalist up to 6 points
            under 80 ms latency).
        deviation: the farthest (m) the plan's points between the robot and the carrot
            may stray from the straight way to it (:func:`carrot`), so that the way does
            not cut the corner a plan goes round at a wall's end; inf: unchecked.
        pursue: a diff-drive robot with continuous actions whose way to the carrot is
            clear (kept ``scan_margin`` from the scan) follows the pursuit arc there
            instead of running its network, turning first where the carrot lies more
            than this many degrees off its heading (:func:`pursuit_spec`,
            :func:`jaxnav.deploy.open_space.pursue`); inf: never (RESULTS round 23: the
            shipped generalist's 45 degrees cut its sharp turns per 10 m by a quarter to
            a half).
    """

    lookahead: float = 1.5
    # benchmarks/RESULTS.md round 18: 0.1 m (with the scan kept 0.1 m clear) fails under
    # sensor faults
    inflate: float = 0.2
    clear: float | None = None
    spacing: float = 0.1
    rotate: float = math.inf
    deviation: float = math.inf
    pursue: float = math.inf

    @property
    def scan_margin(self) -> float:
        """The margin (m) the way to the carrot keeps from the scan: ``clear``, or half
        of ``inflate``."""
        return self.inflate / 2 if self.clear is None else self.clear

    def __post_init__(self) -> None:
        for name in ("lookahead", "spacing"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number of metres, got {v!r}")
        for name in ("inflate", "clear"):
            v = getattr(self, name)
            if name == "clear" and v is None:  # half of inflate
                continue
            if v is None or not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0 m, got {v!r}")
        # inf: never / unchecked; nan and None are refused
        for name, unit, inf in (("rotate", "degrees", "never"), ("deviation", "m", "unchecked")):
            v = getattr(self, name)
            if v is None or not v > 0:
                raise ValueError(f"{name} must be > 0 {unit} (inf: {inf}), got {v!r}")
        if self.pursue is None or not (0 < self.pursue <= 90 or self.pursue == math.inf):
            raise ValueError(f"pursue must be degrees in (0, 90] (inf: never), got {self.pursue!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RouteSpec:
        """A spec from policy.json's ``route`` mapping: the fields above (``rotate`` and
        ``pursue`` in degrees), each optional; a key left out keeps its default
        (``rotate``, ``deviation`` and ``pursue`` off, ``clear`` half of ``inflate``).
        ValueError names an unknown or non-numeric key (JSON has no inf: leave the key
        out)."""
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ValueError(f"route.{unknown[0]} is not a key (known: {', '.join(known)})")
        out = {}
        for k, v in data.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"route.{k} must be a number, got {v!r}")
            out[k] = float(v)
        try:
            return cls(**out)
        except ValueError as e:
            raise ValueError(f"route.{e}") from None

    def to_dict(self) -> dict[str, float]:
        """policy.json's ``route`` mapping (the infinite and derived fields left out)."""
        return {
            k: v for k, v in dataclasses.asdict(self).items() if v is not None and math.isfinite(v)
        }


# s of driving the pursuit arc is checked for (2.2 m at a burger's 0.22 m/s; RESULTS
# round 23 measured 4 s and 10 s within half a turn per 10 m)
PURSUIT_HORIZON = 10.0

_FORM = "astar:LOOKAHEAD[:INFLATE[:CLEAR[:ROTATE[:DEVIATION[:PURSUE]]]]]"


def parse_choice(text: str) -> RouteSpec | None:
    """``off`` -> None, ``astar`` -> the default spec,
    ``astar:LOOKAHEAD[:INFLATE[:CLEAR[:ROTATE[:DEVIATION[:PURSUE]]]]]`` (m, m, m,
    degrees, m, degrees; ROTATE, DEVIATION and PURSUE may be ``inf``) -> that spec
    (ValueError otherwise)."""
    if text == "off":
        return None
    head, _, rest = text.partition(":")
    if head != "astar":
        raise ValueError(f"expected off, astar or {_FORM}, got {text!r}")
    if not rest:
        return RouteSpec()
    parts = rest.split(":")
    if len(parts) > 6:
        raise ValueError(f"expected {_FORM}, got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"expected {_FORM}, got {text!r}") from None
    names = ("lookahead", "inflate", "clear", "rotate", "deviation", "pursue")
    return RouteSpec(**dict(zip(names, values, strict=False)))


def densify(path: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline ``path`` (K, 2) with points inserted evenly into each step longer
    than ``spacing`` m, its own points kept: (P, 2), no step longer than ``spacing``.
    Densifying the result again changes nothing, so a robot given the evaluation's plan
    follows the same points."""
    path = np.asarray(path, np.float64).reshape(-1, 2)
    if len(path) < 2:
        return path.copy()
    seg = np.sqrt((np.diff(path, axis=0) ** 2).sum(-1))
    # sub-steps per step (a step a float32 rounding over ``spacing`` is not split)
    k = np.maximum(np.ceil(seg / spacing - 1e-5), 1).astype(np.int64)
    t = np.concatenate([np.arange(n) / n for n in k])  # fraction along its step
    idx = np.repeat(np.arange(len(seg)), k)
    out = path[idx] + t[:, None] * (path[idx + 1] - path[idx])
    return np.concatenate([out, path[-1:]])


def carrot(
    plan, valid, pos, yaw, scan, beam_angles, width, lookahead: float, xp=np, *, deviation=None
):
    """Each robot's carrot: ``(point, beyond)``, (N, 2) m in the plan's frame and (N,) m,
    the plan's length from it to the goal.

    Args:
        plan: (N, P, 2) each robot's plan points (m), start to goal; valid: (N, P) bool,
            its real points (the rest is padding; at least one per robot).
        pos, yaw: (N, 2) m and (N,) rad, each robot's pose in the plan's frame.
        scan: (N, B) ranges (m) of each robot's beams at ``beam_angles`` (B,) rad (robot
            frame, evenly spaced).
        width: (N,) the half-width of the way kept clear (m): each robot's radius plus
            a margin.
        lookahead: the farthest the carrot may be (m).
        deviation: the farthest (m) the plan's points between the robot and the carrot
            may lie from the straight way to it, or None (or inf): unchecked. The
            allowance starts at the robot's own distance from the plan and narrows to
            ``deviation`` at the carrot, so a robot off its plan may still head back to
            it. O(P^2) a robot.
    """
    d = plan - pos[:, None, :]
    dist = xp.sqrt((d * d).sum(-1))  # (N, P)
    bearing = xp.arctan2(d[..., 1], d[..., 0]) - yaw[:, None]
    b = beam_angles.shape[0]
    spacing = xp.abs(beam_angles[1] - beam_angles[0]) if b > 1 else 2 * math.pi
    off = wrap_angle(bearing[..., None] - beam_angles)  # (N, P, B) each beam off each bearing
    # the one or two beams that bracket the bearing (one a whole spacing off: not)
    near = xp.abs(off) < 0.999 * spacing
    reach = xp.min(xp.where(near, scan[:, None, :], xp.inf), axis=-1)
    line = valid & near.any(-1) & (dist <= reach) & (dist <= lookahead)
    # a return within the width of the segment from the robot to the point is in the way
    ahead, across = scan[:, None, :] * xp.cos(off), scan[:, None, :] * xp.sin(off)
    along = ahead - xp.clip(ahead, 0.0, dist[..., None])
    blocked = along * along + across * across < (width * width)[:, None, None]
    order = xp.arange(plan.shape[1])[None, :]
    nearest = xp.argmin(xp.where(valid, dist, xp.inf), axis=1)
    step = xp.sqrt(((plan[:, 1:] - plan[:, :-1]) ** 2).sum(-1)) * valid[:, 1:]  # (N, P-1)
    if deviation is not None and math.isfinite(deviation):
        line = line & _within(plan, pos, dist, step, nearest, deviation, xp)
    clear = line & ~blocked.any(-1)
    by_disc = xp.max(xp.where(clear, order, -1), axis=1)  # (N,)
    by_line = xp.max(xp.where(line, order, -1), axis=1)
    pick = xp.where(by_disc >= 0, by_disc, xp.where(by_line >= 0, by_line, nearest))
    # beyond[p] = the length of the steps after point p (padding repeats the goal: 0)
    last = xp.zeros_like(dist[:, :1])  # the goal's (and a one-point plan's)
    tail = xp.concatenate([xp.cumsum(step[:, ::-1], axis=1)[:, ::-1], last], axis=1)
    point = xp.take_along_axis(plan, pick[:, None, None], axis=1)[:, 0]
    return point, xp.take_along_axis(tail, pick[:, None], axis=1)[:, 0]


def _within(plan, pos, dist, step, nearest, deviation: float, xp):
    """(N, P) bool: the plan's points between the nearest one and point k all lie within
    the allowance of the straight way from the robot to k (see :func:`carrot`).

    Why the plan and not the scan: a plan pulled taut round a wall's end passes it at
    the planner's margin, and a straight way that strays ``deviation`` from the plan
    passes it at that margin less ``deviation``. The scan sees a wall's end edge-on only
    where a beam falls on it, so the straight way can cut the corner unseen.
    """
    arc = xp.concatenate([xp.zeros_like(dist[:, :1]), xp.cumsum(step, axis=1)], axis=1)
    # (N, 1): the nearest point's arc length, and the robot's distance from it
    start = xp.take_along_axis(arc, nearest[:, None], axis=1)
    off = xp.take_along_axis(dist, nearest[:, None], axis=1)
    chord = plan - pos[:, None, :]  # (N, P, 2) the way to each candidate k
    w = chord[:, :, None, :]  # (N, P_j, 1, 2) each plan point j from the robot
    a = chord[:, None, :, :]  # (N, 1, P_k, 2)
    t = xp.clip((w * a).sum(-1) / xp.maximum((a * a).sum(-1), 1e-12), 0.0, 1.0)
    gap = w - t[..., None] * a
    stray = xp.sqrt((gap * gap).sum(-1))  # (N, P_j, P_k) point j from the way to k
    # the allowance narrows from the robot's own offset to ``deviation`` along the plan
    span = xp.maximum(arc[:, None, :] - start[:, :, None], 1e-9)  # (N, 1, P_k)
    u = xp.clip((arc[:, :, None] - start[:, :, None]) / span, 0.0, 1.0)  # (N, P_j, P_k)
    allow = deviation + xp.maximum(off[:, :, None] - deviation, 0.0) * (1.0 - u)
    j = xp.arange(plan.shape[1])
    between = (j[None, :, None] > nearest[:, None, None]) & (j[None, :, None] < j[None, None, :])
    return ~(between & (stray > allow)).any(axis=1)


def turns_in_place(spec: RouteSpec | None, kinematics: str, continuous: bool) -> bool:
    """Whether a robot following ``spec`` may turn in place (:func:`rotate_in_place`):
    a finite ``spec.rotate``, diff drive (a holonomic robot need not turn) and
    continuous actions (a discrete table may hold no pure turn)."""
    return spec is not None and math.isfinite(spec.rotate) and kinematics == "diff" and continuous


def pursuit_spec(spec: RouteSpec | None, kinematics: str, continuous: bool):
    """The open-space rule a robot following ``spec`` applies to its carrot (an
    :class:`~jaxnav.deploy.open_space.OpenSpaceSpec`: :data:`PURSUIT_HORIZON`, the scan
    margin, ``spec.pursue`` degrees), or None: no finite ``spec.pursue``, or not a
    continuous diff drive (the arc is a diff drive's command). The carrot is shown at
    the way left through it, so the arc aims along its bearing and is checked for
    that far, up to the horizon."""
    if spec is None or not math.isfinite(spec.pursue) or kinematics != "diff" or not continuous:
        return None
    return OpenSpaceSpec(horizon=PURSUIT_HORIZON, margin=spec.scan_margin, rotate=spec.pursue)


def rotate_in_place(action, bearing, rotate: float, stop, xp=np):
    """Continuous diff-drive actions (N, 2) (normalized, as the env and
    :meth:`~jaxnav.deploy.Policy.act` give them), with each robot whose carrot lies at
    ``bearing`` (N,) rad more than ``rotate`` degrees off its heading turning in place
    towards it at its top turn rate: ``(stop, +-1)``, ``stop`` (N,) the a0 that commands
    0 m/s.

    Why: a policy trained on goals ahead of it turns towards one behind it while it
    drives, in an arc, and in a corridor or a doorway the arc meets a wall (round 19's
    pictures). A disc turning in place sweeps no new ground, so the turn is safe
    whatever the scan shows (moving obstacles aside), as Nav2's regulated pure pursuit
    rotates to the path's heading first.
    """
    turn = xp.abs(bearing) > math.radians(rotate)
    spin = xp.stack([stop + 0.0 * bearing, xp.where(bearing >= 0, 1.0, -1.0)], axis=-1)
    return xp.where(turn[:, None], spin.astype(action.dtype), action)
