"""A last-line safety shield for the robot side (NumPy only).

:func:`front_nearest` and :func:`too_close` are the stop rule itself; :func:`shield`
(inside the policy node) and ``scripts/ros1_safety_monitor.py`` (a separate node in front
of it) both decide with them, so the two cannot drift apart.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

FRONT_HALF_ANGLE = math.pi / 6  # rad, half-width of the sector checked ahead


@dataclasses.dataclass(frozen=True)
class ShieldResult:
    v: float  # m/s (or body vx for holonomic robots)
    w: float  # rad/s (or body vy)
    stopped: bool  # forward motion was cut
    reason: str  # "" when nothing was changed


def front_nearest(
    ranges_m: np.ndarray, beam_angles: np.ndarray, front_half_angle: float = FRONT_HALF_ANGLE
) -> float:
    """Nearest return (m) among the beams with |angle| <= ``front_half_angle`` (rad,
    robot frame, any wrapping); ``inf`` when no beam or no finite reading is there.

    Args:
        ranges_m: (B,) ranges in metres; NaN and +inf readings (no return) are ignored.
        beam_angles: (B,) their angles (rad).
    """
    r = np.asarray(ranges_m, np.float64)
    ang = (np.asarray(beam_angles, np.float64) + math.pi) % (2 * math.pi) - math.pi
    front = (np.abs(ang) <= front_half_angle) & ~np.isnan(r)
    return float(np.min(r[front])) if front.any() else math.inf


def too_close(nearest_m: float, stop_distance: float) -> bool:
    """The stop decision: the nearest return ahead is under ``stop_distance`` m
    (strictly; a reading exactly at the threshold passes)."""
    return nearest_m < stop_distance


def shield(
    v: float,
    w: float,
    ranges_m: np.ndarray,
    beam_angles: np.ndarray,
    min_v: float,
    max_v: float,
    max_w: float,
    stop_distance: float = 0.2,
    front_half_angle: float = FRONT_HALF_ANGLE,
) -> ShieldResult:
    """Clamp a (v, omega) command to the limits and stop forward motion when the nearest
    return in the front arc (|angle| <= ``front_half_angle``) is under ``stop_distance``
    metres. Turning in place stays allowed, so the robot can turn away.
    """
    reasons = []
    vc = float(np.clip(v, min_v, max_v))
    wc = float(np.clip(w, -max_w, max_w))
    if vc != v or wc != w:
        reasons.append("clamped to limits")
    nearest = front_nearest(ranges_m, beam_angles, front_half_angle)
    stopped = vc > 0 and too_close(nearest, stop_distance)
    if stopped:
        vc = 0.0
        reasons.append(f"obstacle {nearest:.2f} m ahead (< {stop_distance:.2f} m): forward stop")
    return ShieldResult(vc, wc, stopped, "; ".join(reasons))
