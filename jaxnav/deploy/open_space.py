"""Straight to the goal when the way there is clear: a hybrid controller for policies
with continuous actions (holonomic: :func:`open_space`; diff drive: :func:`pursue`, a
pursuit arc).

A learned collision-avoidance policy is needed where others are close. Where nothing
is, it is only a worse way of driving in a straight line: the shipped multi-robot
policy bends its path even alone (RESULTS, round 16) and can stop at a fixed point
of its mean short of its goal (round 9). Fan et al. 2020 (IJRR, "hybrid-RL") switch
such a policy to a plain go-to-goal controller when the robot's surroundings are free.
This module does that with the test the velocity filter already makes
(:func:`jaxnav.deploy.velocity_filter.first_contacts`): the go-to-goal velocity (full
speed along the goal bearing) replaces the network's command when, if everything kept
its current velocity, it would touch no neighbour disc (grown by ``margin``) and no
lidar return within ``horizon`` s, or before the robot reaches its goal if that comes
sooner. A disc or return only past the goal never blocks the way.

With ``detour`` > 0 the rule also tries the goal bearing turned by 30, 60, ... degrees
(up to ``detour``, right first), each at full speed and clear for the whole horizon.
It takes the smallest such turn, but only where the network's own command makes no
headway (under :data:`NO_HEADWAY` of the top speed toward the goal): a robot that stands
in the open beside a parked one, its straight way just blocked, goes round instead of
waiting for the time limit (the crossing stalls of RESULTS rounds 9-17). Measured in
round 17: no gain on the shipped policy, so it ships off.

With ``near`` > 0 the rule stays off while any neighbour disc's edge is within
``near`` m of the robot's, whether on the way or not: a standing neighbour's next move
is unknown, and four robots that all see a clear way across a small circle at once
meet in its middle (RESULTS round 17: it halves that loss for one seed, gains nothing
on the shipped one, and ships off).

Everything is read from the observation the policy itself receives (the goal, the
robot's radius, top speed and velocity, the neighbour slots and the latest lidar frame;
a return on a neighbour's disc is that neighbour, moving), so the robot side
(:class:`jaxnav.deploy.Policy`, NumPy) and the evaluation
(:func:`jaxnav.eval.controller.open_spaced`, JAX) compute the same thing from the same
vector, through the one implementation here (``xp`` is ``numpy`` or ``jax.numpy``).
It runs before the velocity filter, which still has the last word.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from jaxnav.deploy.velocity_filter import first_contacts, neighbor_discs, static_returns

DETOUR_STEP = 30.0  # degrees between the detour headings tried
ARC_SAMPLES = 32  # points a diff-drive robot's arc is tested at (the robot's disc at each)
# a network command with less than this much of the top speed toward the goal makes no
# headway: only then may a detour replace it
NO_HEADWAY = 0.25


@dataclasses.dataclass(frozen=True)
class OpenSpaceSpec:
    """When the way to the goal counts as clear (``open_space`` in policy.json)."""

    horizon: float = 4.0  # s the go-to-goal velocity must stay contact-free
    margin: float = 0.3  # m added to every neighbour's radius and kept from lidar returns
    # degrees: where the network makes no headway and the way to the goal is blocked,
    # the goal bearing turned by up to this much (in DETOUR_STEP steps, right first)
    # that is clear for the horizon; 0 for none
    detour: float = 0.0
    # m: the rule stays off while any neighbour disc's edge is within this of the
    # robot's, on the way or not (others move unpredictably; walls do not); 0 for none
    near: float = 0.0
    # degrees, diff drive only: with the goal farther than this off the heading the robot
    # turns in place until it is this far off, then follows the arc through the goal
    rotate: float = 30.0

    def __post_init__(self) -> None:
        if not self.horizon > 0:
            raise ValueError(f"open_space.horizon must be > 0 s, got {self.horizon}")
        if not self.margin >= 0:
            raise ValueError(f"open_space.margin must be >= 0 m, got {self.margin}")
        if not self.near >= 0:
            raise ValueError(f"open_space.near must be >= 0 m, got {self.near}")
        if not 0 <= self.detour <= 180:
            raise ValueError(f"open_space.detour must be degrees in [0, 180], got {self.detour}")
        # 0 would leave only the turn, whose rate law chatters about the goal's bearing
        if not 0 < self.rotate <= 90:
            raise ValueError(f"open_space.rotate must be degrees in (0, 90], got {self.rotate}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> OpenSpaceSpec:
        """A spec from policy.json's ``open_space`` mapping (ValueError naming an unknown
        or non-numeric key)."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"open_space.{unknown[0]} is not a key (known: {sorted(known)})")
        out = {}
        for k, v in data.items():
            try:
                out[k] = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"open_space.{k} must be a number, got {v!r}") from None
        return cls(**out)

    def to_dict(self) -> dict[str, float]:
        """policy.json's ``open_space`` mapping."""
        return dataclasses.asdict(self)


def detour_turns(detour_deg: float) -> list[float]:
    """The turns (rad) tried from the goal bearing: 0, then -1, +1, -2, +2, ... steps of
    :data:`DETOUR_STEP` degrees up to ``detour_deg`` (right, clockwise, first: the side
    that two robots meeting head on both keep to)."""
    steps = int(detour_deg // DETOUR_STEP + 1e-9)
    return [0.0] + [
        math.radians(sign * k * DETOUR_STEP) for k in range(1, steps + 1) for sign in (-1, 1)
    ]


def parse_choice(text: str) -> OpenSpaceSpec | None:
    """A command-line value: ``off`` (None), ``on`` (the default rule) or
    ``HORIZON[:MARGIN[:DETOUR[:NEAR[:ROTATE]]]]`` (s, m, degrees, m, degrees).
    ValueError with a one-line reason otherwise."""
    if text in ("off", "on"):
        return None if text == "off" else OpenSpaceSpec()
    try:
        values = [float(p) for p in text.split(":")]
    except ValueError:
        values = []
    if not 1 <= len(values) <= 5:
        raise ValueError(
            "expected off, on or HORIZON[:MARGIN[:DETOUR[:NEAR[:ROTATE]]]] (s, m, degrees, m, "
            f"degrees), got {text!r}"
        )
    return OpenSpaceSpec(*values)


def open_space(
    obs,
    action,
    slices: Mapping[str, Sequence[int]],
    beam_angles,
    max_range: float,
    spec: OpenSpaceSpec,
    xp=np,
):
    """Replace holonomic actions by the go-to-goal command where the way is clear (or,
    with ``spec.detour``, by a clear detour where the network makes no headway).

    Args:
        obs: (N, D) observations (the layout of ``slices``, any number of neighbour
            slots after ``slices["neighbors"][0]``).
        action: (N, 2) the network's normalized actions (body velocity over ``max_v``).
        slices: the observation's index ranges (policy.json ``observation.slices``).
        beam_angles: (B,) the lidar beams' angles in the robot frame (rad).
        max_range: the lidar range (m) the observation's ranges are divided by.

    Returns:
        the actions (N, 2), and (N,) bool: whether each was replaced.
    """
    g = slices["goal"][0]
    dist, bearing = obs[:, g], obs[:, g + 1 : g + 3]  # metres; cos, sin
    own = slices["self"][0]
    radius, max_v = obs[:, own], obs[:, own + 1]
    goal = bearing / xp.maximum(xp.linalg.norm(bearing, axis=-1, keepdims=True), 1e-9)
    turns = xp.asarray(detour_turns(spec.detour), goal.dtype)  # (C,) rad, 0 first
    c, s = xp.cos(turns)[None], xp.sin(turns)[None]
    heads = xp.stack(  # (N, C, 2) unit headings, the goal's turned by each
        [c * goal[:, :1] - s * goal[:, 1:], s * goal[:, :1] + c * goal[:, 1:]], axis=-1
    )
    v = heads * max_v[:, None, None]  # m/s, robot frame
    # the way to the goal counts until the robot is there (contacts after that are not
    # on it); a detour's for the whole horizon
    until = xp.where(
        turns[None] == 0,
        xp.minimum(spec.horizon, dist / xp.maximum(max_v, 1e-9))[:, None],
        spec.horizon,
    )  # (N, C) s

    t_disc, t_wall = first_contacts(
        obs, slices, beam_angles, max_range, v, v, spec.margin, spec.margin, xp
    )  # (N, C) each
    valid, pos, rad, _ = neighbor_discs(obs, slices)  # (N, K)
    gap = xp.linalg.norm(pos, axis=-1) - radius[:, None] - rad  # (N, K) edge to edge, m
    alone = ~xp.any(valid & (gap < spec.near), axis=-1)  # (N,)
    ok = (t_disc >= until) & (t_wall >= until) & ((dist > 0) & alone)[:, None]  # (N, C)
    headway = xp.sum(xp.clip(action, -1.0, 1.0) * goal, axis=-1)  # toward the goal, of top
    ok = ok & ((turns[None] == 0) | (headway < NO_HEADWAY)[:, None])
    pick = xp.argmax(ok, axis=-1)  # the smallest clear turn (turns are in that order)
    take = xp.take_along_axis(heads, pick[:, None, None], axis=1)[:, 0]
    replaced = xp.any(ok, axis=-1)
    return xp.where(replaced[:, None], take, action), replaced


def pursuit_unsupported(actions: str, spec: OpenSpaceSpec) -> str:
    """Why a diff-drive robot with ``actions`` cannot take ``spec`` ("" when it can)."""
    if actions != "continuous":
        return f"needs continuous actions for a diff-drive robot (this one: {actions!r})"
    if spec.detour > 0:
        return f"detour must be 0 for a diff-drive robot (got {spec.detour:g})"
    return ""


def pursue(
    obs,
    action,
    slices: Mapping[str, Sequence[int]],
    beam_angles,
    max_range: float,
    spec: OpenSpaceSpec,
    min_v,
    max_w,
    max_acc_w,
    xp=np,
):
    """The open-space rule for continuous diff-drive actions: where the way to the goal
    is clear, a pursuit command along it replaces the network's.

    The command (regulated pure pursuit with the goal as its look-ahead point):

    * the goal within ``spec.rotate`` degrees of the heading: the circular arc that
      leaves along the heading and ends at the goal (curvature 2 sin(bearing) /
      distance), at top speed or slower where that would turn faster than ``max_w``.
      Re-aimed every tick it is the same circle: one turn of one sign, no weave, at
      most rotate / sin(rotate) times the straight line (1.047 at 30 degrees);
    * farther off: the turn towards it at the top turn rate, slowing so that the
      acceleration limit ``max_acc_w`` lands it on the goal (omega = sqrt(2 max_acc_w
      |bearing|)), while driving at top speed where everything within the path that
      drives (top speed times the time to turn the bearing from rest: 0.31 m for a
      TurtleBot3 burger turning 90 degrees) of the robot's disc, grown by the margin,
      is clear, in place otherwise. Standing to turn is what the speed's variation
      counts.

    The way counts as clear when the robot's disc, grown by ``spec.margin``, at
    :data:`ARC_SAMPLES` points along the arc (from the heading the turn ends at, up to
    the goal or ``spec.horizon`` s of driving; for a burger at most 7 cm apart, so a
    return may sit 3 mm inside the margin between two of them) touches no static lidar
    return of the latest frame and no neighbour disc where that disc will be then
    (constant velocity, after any turn). ``spec.near`` works as for holonomic robots;
    ``spec.detour`` must be 0. Given a plan's carrot (:mod:`jaxnav.deploy.route`), the
    goal it reads is the carrot's bearing at the way left through it, so the arc aims
    along that bearing, flatter than the arc through the carrot itself, and is checked
    along its own course.

    Args:
        obs, slices, beam_angles, max_range: as :func:`open_space`.
        action: (N, 2) the network's normalized actions (a0 -> v on [min_v, max_v],
            a1 -> omega / max_w).
        min_v, max_w, max_acc_w: the robot's slowest speed (m/s), top turn rate
            (rad/s) and turn acceleration limit (rad/s^2).

    Returns:
        the actions (N, 2), and (N,) bool: whether each was replaced.
    """
    g = slices["goal"][0]
    dist = obs[:, g]
    bearing = xp.arctan2(obs[:, g + 2], obs[:, g + 1])
    own = slices["self"][0]
    radius, max_v = obs[:, own], obs[:, own + 1]
    lim = math.radians(spec.rotate)
    arc_b = xp.clip(bearing, -lim, lim)  # the goal's bearing once any turn is done
    turn = arc_b != bearing  # (N,) turning towards the goal first
    kappa = 2.0 * xp.sin(arc_b) / xp.maximum(dist, 1e-6)  # 1/m, signed
    v = xp.minimum(max_v, max_w / xp.maximum(xp.abs(kappa), 1e-9))  # m/s along the arc
    # arc length to the goal: distance * b / sin b (b -> 0: the distance)
    small = xp.abs(arc_b) < 1e-6
    b_safe = xp.where(small, 1.0, arc_b)
    length = dist * xp.where(small, 1.0, b_safe / xp.sin(b_safe))
    length = xp.minimum(length, spec.horizon * v)
    u = length[:, None] * xp.linspace(0.0, 1.0, ARC_SAMPLES)[None]  # (N, S) m along it
    head = (bearing - arc_b)[:, None] + 0.5 * kappa[:, None] * u  # chord headings
    chord = u * xp.sinc(kappa[:, None] * u / (2.0 * math.pi))  # sinc(x) = sin(pi x) / (pi x)
    path = xp.stack([chord * xp.cos(head), chord * xp.sin(head)], axis=-1)  # (N, S, 2)
    when = u / xp.maximum(v, 1e-9)[:, None]  # (N, S) s

    valid, pos, rad, rel_vel = neighbor_discs(obs, slices)  # (N, K)
    # a diff drive's velocity slot is (v / max_v, omega / max_w): its body velocity is (v, 0)
    v_now = obs[:, slices["velocity"][0]] * max_v
    vel = xp.stack([v_now, 0.0 * v_now], axis=-1)
    moving = rel_vel + vel[:, None]  # (N, K, 2) each disc's own velocity, robot frame
    b_abs = xp.abs(bearing)
    t_turn = xp.where(
        b_abs * max_acc_w < max_w**2,
        2.0 * xp.sqrt(b_abs / max_acc_w),
        b_abs / max_w + max_w / max_acc_w,
    )  # s to turn the bearing from rest (triangular rate profile, or capped at max_w)
    # the discs move on while the robot turns first
    when = when + xp.where(turn, t_turn, 0.0)[:, None]
    there = pos[:, None] + moving[:, None] * when[..., None, None]  # (N, S, K, 2)
    gap = xp.linalg.norm(there - path[:, :, None], axis=-1) - (radius[:, None] + rad)[:, None]
    disc_ok = ~xp.any(valid[:, None] & (gap < spec.margin), axis=(1, 2))
    points, is_point = static_returns(obs, slices, beam_angles, max_range, pos, rad, valid, xp)
    near_wall = (
        xp.linalg.norm(points[:, None] - path[:, :, None], axis=-1)
        < (radius + spec.margin)[:, None, None]
    )  # (N, S, B)
    wall_ok = ~xp.any(is_point[:, None] & near_wall, axis=(1, 2))
    edge = xp.linalg.norm(pos, axis=-1) - radius[:, None] - rad  # (N, K)
    alone = ~xp.any(valid & (edge < spec.near), axis=-1)
    replaced = disc_ok & wall_ok & alone & (dist > 0)

    # a turn at top speed: no farther from here than the path it drives while turning
    loop = max_v * t_turn  # (N,) m
    reach = radius + spec.margin + loop
    loop_ok = ~xp.any(is_point & (xp.linalg.norm(points, axis=-1) < reach[:, None]), axis=-1)
    loop_ok = loop_ok & ~xp.any(valid & (edge < (spec.margin + loop)[:, None]), axis=-1)
    span = xp.maximum(max_v - min_v, 1e-9)
    w_turn = xp.minimum(max_w, xp.sqrt(2.0 * max_acc_w * b_abs))  # rad/s
    v_turn = xp.where(loop_ok, max_v, 0.0)
    a_turn = xp.stack([2.0 * (v_turn - min_v) / span - 1.0, xp.sign(bearing) * w_turn / max_w], -1)
    # a robot that cannot stop (min_v > 0) drives the arc at min_v at least, and turns
    # only where the loop is clear
    v = xp.maximum(v, min_v)
    replaced = replaced & (~turn | loop_ok | (min_v <= 0))
    a_arc = xp.stack([2.0 * (v - min_v) / span - 1.0, v * kappa / max_w], -1)
    take = xp.clip(xp.where(turn[:, None], a_turn, a_arc), -1.0, 1.0).astype(action.dtype)
    return xp.where(replaced[:, None], take, action), replaced
