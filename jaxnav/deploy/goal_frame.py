"""A goal-aligned frame for holonomic policies with a full-circle lidar.

A holonomic robot here never turns: its heading is drawn at reset and stays, so its
body frame is an arbitrary rotation of the world. A trained network is not exactly
rotation-equivariant, though. In open space, at rest, the shipped multi-robot policy
heads up to 78 degrees off its goal, by an amount that depends on where the goal lies in
the body frame (benchmarks/RESULTS.md, round 16), and its paths bend accordingly.

With ``B`` beams spread evenly over the full circle, turning the frame by a whole number
``k`` of beam spacings (``k * 2 pi / B``) is exact: the scan rolls by ``k`` beams and
every vector in the observation (the goal's bearing, the velocity, the previous action,
the neighbours' positions and velocities) turns by the same angle. The goal frame turns
each observation by the ``k`` that brings the goal's bearing nearest one fixed
``bearing``, runs the network there and turns its action back. The network so sees
every goal at that bearing, to within half a beam spacing: CADRL's goal-aligned frame
(Chen et al. 2017), on the lidar's own rotation group. Nothing is retrained; the
observations it sees are ones it trained on (headings are uniform), only chosen
consistently.

One implementation for NumPy (the robot side, :class:`jaxnav.deploy.Policy`) and
jax.numpy (the evaluation, :func:`jaxnav.eval.controller.goal_framed`): ``xp``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from jaxnav.deploy.neighbors import NEIGHBOR_FEATURES  # x, y, vx, vy, radius, flag

PARTS = ("lidar", "goal", "velocity", "prev_action", "self", "neighbors")


def supports(kinematics: str, actions: str, fov: float) -> bool:
    """Whether a policy can run in the goal frame: a holonomic robot (its heading is
    arbitrary), continuous actions (a vector to turn back) and a full-circle lidar."""
    return kinematics == "holonomic" and actions == "continuous" and fov >= 2 * math.pi - 1e-4


def unsupported(kinematics: str, actions: str, fov: float) -> str:
    """Why a policy cannot run in the goal frame ("" when it can), for error messages."""
    if supports(kinematics, actions, fov):
        return ""
    return (
        "needs a holonomic robot with continuous actions and a full-circle lidar (this one: "
        f"{kinematics}, {actions}, lidar fov {fov:.3f} rad)"
    )


def parse_bearing(text: str) -> float:
    """A bearing in degrees from a command-line value (ValueError unless a finite
    number)."""
    deg = float(text)
    if not math.isfinite(deg):
        raise ValueError(f"bearing {text!r} is not finite")
    return deg


def frame_steps(obs, slices: Mapping[str, Sequence[int]], num_beams: int, bearing: float, xp=np):
    """(N,) int: the beam steps ``k`` in [0, B) to turn each observation (N, D) by so that
    its goal's bearing lands nearest ``bearing`` (rad, robot frame)."""
    g = slices["goal"][0]
    phi = xp.arctan2(obs[:, g + 2], obs[:, g + 1])
    k = xp.round((phi - bearing) * num_beams / (2 * math.pi)).astype(xp.int32)
    return k % num_beams


def _turn(v, c, s, xp):
    """Vectors (..., 2) turned by the angle whose cosine and sine are ``c``, ``s``
    (broadcast against ``v[..., 0]``)."""
    x, y = v[..., 0], v[..., 1]
    return xp.stack([x * c - y * s, x * s + y * c], axis=-1)


def to_goal_frame(obs, k, slices: Mapping[str, Sequence[int]], num_beams: int, xp=np):
    """Observations (N, D) seen from frames turned by ``k`` (N,) beam steps: each frame's
    beams rolled by ``k``, every vector turned by ``-k`` steps (any number of neighbour
    slots after ``slices["neighbors"][0]``).

    Raises:
        ValueError: a layout with parts this module does not know how to turn.
    """
    unknown = sorted(set(slices) - set(PARTS))
    if unknown:
        raise ValueError(f"goal_frame: cannot turn observation parts {unknown}")
    n = obs.shape[0]
    step = 2 * math.pi / num_beams
    c, s = xp.cos(-k * step)[:, None], xp.sin(-k * step)[:, None]
    lo, hi = slices["lidar"]
    frames = obs[:, lo:hi].reshape(n, -1, num_beams)
    # beam j of the turned frame looks where beam j + k of the body frame does
    idx = (xp.arange(num_beams)[None, :] + k[:, None]) % num_beams
    scan = xp.take_along_axis(frames, idx[:, None, :], axis=2).reshape(n, hi - lo)

    def vec(start):
        return _turn(obs[:, start : start + 2], c[:, 0], s[:, 0], xp)

    g = slices["goal"][0]
    nb = slices["neighbors"][0]
    slots = obs[:, nb:].reshape(n, -1, NEIGHBOR_FEATURES)
    pos, vel = _turn(slots[..., 0:2], c, s, xp), _turn(slots[..., 2:4], c, s, xp)
    slots = xp.concatenate([pos, vel, slots[..., 4:]], axis=-1).reshape(n, -1)
    own = slices["self"][0]
    return xp.concatenate(
        [
            scan,
            obs[:, g : g + 1],
            vec(g + 1),  # the goal's (cos, sin)
            vec(slices["velocity"][0]),
            # the previous action stays in the action box it trained in
            xp.clip(vec(slices["prev_action"][0]), -1.0, 1.0),
            obs[:, own : own + 2],
            slots,
        ],
        axis=1,
    )


def from_goal_frame(action, k, num_beams: int, xp=np):
    """Normalized actions (N, 2) chosen in frames turned by ``k`` (N,) beam steps, turned
    back into the body frame. Each is first scaled into the unit disc (the speed cap
    the simulator applies anyway), so that the turned action stays in [-1, 1]^2 and
    keeps its direction."""
    a = xp.clip(action, -1.0, 1.0)
    a = a / xp.maximum(1.0, xp.linalg.norm(a, axis=-1))[:, None]
    step = 2 * math.pi / num_beams
    return _turn(a, xp.cos(k * step), xp.sin(k * step), xp)


def in_goal_frame(network, obs, slices, num_beams: int, bearing: float, xp=np):
    """``network(obs') -> (N, 2)`` run on observations (N, D) turned into the goal frame,
    its actions turned back: the normalized body-frame actions (N, 2)."""
    k = frame_steps(obs, slices, num_beams, bearing, xp)
    return from_goal_frame(network(to_goal_frame(obs, k, slices, num_beams, xp)), k, num_beams, xp)
