"""A velocity-obstacle safety filter between a holonomic policy and its robot.

The policy proposes a velocity. The filter keeps it when, if everything kept its
current velocity, no disc the robot sees and no lidar return would be touched within a
time horizon (a velocity obstacle, Fiorini & Shiller 1998). Otherwise it sends the
candidate velocity nearest the proposal that is safe for the horizon: the proposal
slowed down, turned by up to 180 degrees, or a standstill. When none is safe, it sends
the one whose first contact comes last.

The filter is a pure function of the observation the policy itself receives: the
neighbour slots, the robot's own radius, top speed and velocity, and the latest lidar
frame. The robot side (:class:`jaxnav.deploy.Policy`, NumPy) and the evaluation
(:func:`jaxnav.eval.controller.filtered`, JAX) therefore compute the same thing from the
same vector, through the one implementation here. ``xp`` is ``numpy`` or
``jax.numpy``.

* Each neighbour slot gives a disc's position, radius and velocity (the slot's relative
  velocity plus the robot's own). Discs are checked over ``horizon`` s and grown by
  ``margin`` m.
* Lidar returns are static points, checked over ``wall_horizon`` s. A return within
  :data:`POINT_IN_DISC` m of a neighbour's edge belongs to that neighbour, which its slot
  already describes with its motion. Discs beyond the K slots stay static points.
* The candidates are the proposal ``u`` itself, then speeds 1, 0.6 and 0.3 times
  ``max(|u|, max_v / 2)`` in 12 directions 30 degrees apart (starting at ``u``'s
  direction), then a standstill.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from jaxnav.deploy.neighbors import NEIGHBOR_FEATURES  # x, y, vx, vy, radius, flag

SPEEDS = (1.0, 0.6, 0.3)  # candidate speeds, as fractions of the reference speed
TURNS = tuple(math.radians(30.0 * k) for k in range(12))  # from the proposal's direction
NUM_CANDIDATES = 2 + len(SPEEDS) * len(TURNS)
POINT_IN_DISC = 0.15  # m: a lidar return this close to a neighbour's edge is that neighbour


@dataclasses.dataclass(frozen=True)
class FilterSpec:
    """What the filter checks (``velocity_filter`` in policy.json)."""

    horizon: float = 1.0  # s without touching any neighbour disc
    margin: float = 0.05  # m added to every neighbour's radius
    wall_horizon: float = 0.5  # s without touching any lidar return
    wall_margin: float = 0.02  # m kept from lidar returns
    # each neighbour takes half of the avoidance (a reciprocal velocity obstacle, van den
    # Berg et al. 2008): a candidate v is judged as 2 v - (current velocity), so smaller
    # changes clear a conflict; right for robots that all run the filter, or give way
    reciprocal: bool = False

    def __post_init__(self) -> None:
        for name, positive, unit in (
            ("horizon", True, "s"),
            ("wall_horizon", True, "s"),
            ("margin", False, "m"),
            ("wall_margin", False, "m"),
        ):
            v = getattr(self, name)
            if not (v > 0 if positive else v >= 0):
                bound = "> 0" if positive else ">= 0"
                raise ValueError(f"velocity_filter.{name} must be {bound} {unit}, got {v}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FilterSpec:
        """A spec from policy.json's ``velocity_filter`` mapping (ValueError naming an
        unknown or bad key)."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"velocity_filter.{unknown[0]} is not a key (known: {sorted(known)})")
        if not isinstance(data.get("reciprocal", False), bool):
            raise ValueError(
                f"velocity_filter.reciprocal must be true or false, got {data['reciprocal']!r}"
            )
        return cls(**{k: v if k == "reciprocal" else float(v) for k, v in data.items()})


def parse_choice(text: str) -> FilterSpec | None:
    """``off`` -> None, ``on`` -> the default spec, ``HORIZON:MARGIN:WALL_HORIZON[:r]``
    (s, m, s; ``:r`` the reciprocal check) -> that spec (ValueError otherwise)."""
    if text == "off":
        return None
    if text == "on":
        return FilterSpec()
    parts = text.split(":")
    reciprocal = len(parts) == 4 and parts[3] == "r"
    if len(parts) != 3 + reciprocal:
        raise ValueError(f"expected on, off or HORIZON:MARGIN:WALL_HORIZON[:r], got {text!r}")
    try:
        horizon, margin, wall = (float(x) for x in parts[:3])
    except ValueError:
        raise ValueError(
            f"expected on, off or HORIZON:MARGIN:WALL_HORIZON[:r], got {text!r}"
        ) from None
    return FilterSpec(horizon=horizon, margin=margin, wall_horizon=wall, reciprocal=reciprocal)


def supports(kinematics: str, actions: str) -> bool:
    """Whether a robot of ``kinematics`` (``diff``/``holonomic``) with ``actions``
    (``continuous``, ``discrete``, ``discrete5``, ...) can take the filter: it picks
    among body velocities, so holonomic with continuous actions only."""
    return kinematics == "holonomic" and actions == "continuous"


def candidate_velocities(u, max_v, xp=np):
    """(N, C) x 2 candidate velocities (m/s, robot frame) for proposals ``u`` (N, 2) and
    top speeds ``max_v`` (N,): ``u`` itself first, a standstill last."""
    speed = xp.linalg.norm(u, axis=-1)
    heading = xp.where(speed > 1e-6, xp.arctan2(u[:, 1], u[:, 0]), 0.0)
    ref = xp.maximum(speed, 0.5 * max_v)
    ang = heading[:, None] + xp.asarray(TURNS, u.dtype)[None]  # (N, T)
    unit = xp.stack([xp.cos(ang), xp.sin(ang)], axis=-1)  # (N, T, 2)
    speeds = ref[:, None] * xp.asarray(SPEEDS, u.dtype)[None]  # (N, S)
    ring = (speeds[:, :, None, None] * unit[:, None]).reshape(u.shape[0], -1, 2)
    return xp.concatenate([u[:, None], ring, xp.zeros_like(u[:, None])], axis=1)


def time_to_contact(p, w, r, xp=np):
    """Time (s) until a point at ``p`` moving at ``w`` (..., 2; relative to the robot)
    first comes within ``r`` (...) of it; inf if never. A point already within: 0 while
    closing in, inf while moving apart (backing out of a contact is safe)."""
    a = xp.sum(w * w, axis=-1)
    b = xp.sum(p * w, axis=-1)
    c = xp.sum(p * p, axis=-1) - r * r
    disc = b * b - a * c
    t = (-b - xp.sqrt(xp.maximum(disc, 0.0))) / xp.maximum(a, 1e-12)
    t = xp.where((b < 0) & (disc > 0), xp.maximum(t, 0.0), xp.inf)
    return xp.where(c <= 0, xp.where(b < 0, 0.0, xp.inf), t)


def static_returns(obs, slices, beam_angles, max_range, pos, rad, valid, xp=np):
    """The latest lidar frame as points (N, B, 2) (m, robot frame) and which of them are
    static returns (N, B) bool: a return (short of ``max_range``) not within
    :data:`POINT_IN_DISC` of a valid neighbour slot's disc (``pos`` (N, K, 2), ``rad``
    (N, K), ``valid`` (N, K)), which the slot already describes with its motion."""
    b = beam_angles.shape[0]
    end = slices["lidar"][1]
    ranges = obs[:, end - b : end] * max_range  # metres (N, B)
    points = ranges[..., None] * xp.stack([xp.cos(beam_angles), xp.sin(beam_angles)], -1)
    return points, off_discs(points, ranges < max_range * (1.0 - 1e-4), pos, rad, valid, xp)


def off_discs(points, point_valid, pos, rad, valid, xp=np):
    """(N, B) bool: the valid points (N, B, 2) not within :data:`POINT_IN_DISC` m of the
    edge of any valid disc (``pos`` (N, K, 2), ``rad`` (N, K), ``valid`` (N, K), the same
    frame): the returns a tracked disc's own motion already describes are left out."""
    edge = xp.linalg.norm(points[:, :, None] - pos[:, None], axis=-1) - rad[:, None]  # (N,B,K)
    return point_valid & ~xp.any(valid[:, None] & (edge < POINT_IN_DISC), axis=-1)


def neighbor_discs(obs, slices: Mapping[str, Sequence[int]]):
    """The neighbour slots of observations (N, D): which hold a disc (N, K) bool, their
    positions (N, K, 2) m and radii (N, K) m, and their velocities relative to the robot
    (N, K, 2) m/s, all in the robot frame."""
    slots = obs[:, slices["neighbors"][0] :].reshape(obs.shape[0], -1, NEIGHBOR_FEATURES)
    return slots[..., 5] > 0.5, slots[..., 0:2], slots[..., 4], slots[..., 2:4]


def first_contacts(
    obs,
    slices: Mapping[str, Sequence[int]],
    beam_angles,
    max_range: float,
    v_discs,
    v_returns,
    margin: float,
    return_margin: float,
    xp=np,
):
    """Times (s) to the first contact of a robot moving at each of C candidate velocities,
    everything else keeping its velocity: (N, C) with any neighbour disc of the slots
    (grown by ``margin`` m; velocities ``v_discs`` (N, C, 2)) and (N, C) with any static
    lidar return of the latest frame (kept ``return_margin`` m from; velocities
    ``v_returns`` (N, C, 2)). Velocities in m/s, robot frame; inf: never."""
    own = slices["self"][0]
    radius, max_v = obs[:, own], obs[:, own + 1]
    vel = obs[:, slices["velocity"][0] : slices["velocity"][1]] * max_v[:, None]
    valid, pos, rad, rel_vel = neighbor_discs(obs, slices)
    moving = rel_vel + vel[:, None]  # each disc's own velocity, robot frame
    reach = radius[:, None] + rad + margin  # (N, K)
    t_disc = time_to_contact(
        pos[:, None], moving[:, None] - v_discs[:, :, None], reach[:, None], xp
    )  # (N, C, K)
    t_disc = xp.min(xp.where(valid[:, None], t_disc, xp.inf), axis=-1, initial=xp.inf)

    points, is_point = static_returns(obs, slices, beam_angles, max_range, pos, rad, valid, xp)
    t_wall = time_to_contact(
        points[:, None], -v_returns[:, :, None], (radius + return_margin)[:, None, None], xp
    )  # (N, C, B)
    return t_disc, xp.min(xp.where(is_point[:, None], t_wall, xp.inf), axis=-1)


def filter_velocity(
    obs,
    action,
    slices: Mapping[str, Sequence[int]],
    beam_angles,
    max_range: float,
    spec: FilterSpec,
    xp=np,
):
    """Filter holonomic actions given the observations they were chosen from.

    Args:
        obs: (N, D) observations (the layout of ``slices``, any number of neighbour
            slots after ``slices["neighbors"][0]``).
        action: (N, 2) normalized actions in [-1, 1]: body velocity over ``max_v``.
        slices: the observation's index ranges (policy.json ``observation.slices``).
        beam_angles: (B,) the lidar beams' angles in the robot frame (rad).
        max_range: the lidar range (m) the observation's ranges are divided by.

    Returns:
        the filtered actions (N, 2) and whether each one was changed (N,) bool.
    """
    max_v = obs[:, slices["self"][0] + 1]
    vel = obs[:, slices["velocity"][0] : slices["velocity"][1]] * max_v[:, None]
    u = xp.clip(action, -1.0, 1.0) * max_v[:, None]
    u = u * xp.minimum(1.0, max_v / xp.maximum(xp.linalg.norm(u, axis=-1), 1e-12))[:, None]
    cand = candidate_velocities(u, max_v, xp)  # (N, C, 2)

    judged = 2.0 * cand - vel[:, None] if spec.reciprocal else cand  # (N, C, 2)
    t_disc, t_wall = first_contacts(
        obs, slices, beam_angles, max_range, judged, cand, spec.margin, spec.wall_margin, xp
    )

    safe = (t_disc >= spec.horizon) & (t_wall >= spec.wall_horizon)
    dist = xp.sum((cand - u[:, None]) ** 2, axis=-1)
    # nothing safe: the candidate whose first contact (in horizons) comes last
    last = xp.minimum(t_disc / spec.horizon, t_wall / spec.wall_horizon) - 1e-3 * dist
    score = xp.where(xp.any(safe, axis=-1, keepdims=True), xp.where(safe, -dist, -xp.inf), last)
    pick = xp.argmax(score, axis=-1)
    out = xp.take_along_axis(cand, pick[:, None, None], axis=1)[:, 0]
    return out / xp.maximum(max_v, 1e-9)[:, None], pick != 0
