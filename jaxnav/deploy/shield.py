"""A last-line safety shield for the robot side (NumPy only)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class ShieldResult:
    v: float  # m/s (or body vx for holonomic robots)
    w: float  # rad/s (or body vy)
    stopped: bool  # forward motion was cut
    reason: str  # "" when nothing was changed


def shield(
    v: float,
    w: float,
    ranges_m: np.ndarray,
    beam_angles: np.ndarray,
    min_v: float,
    max_v: float,
    max_w: float,
    stop_distance: float = 0.2,
    front_half_angle: float = math.pi / 6,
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
    ang = (np.asarray(beam_angles) + math.pi) % (2 * math.pi) - math.pi
    front = np.abs(ang) <= front_half_angle
    nearest = float(np.min(np.asarray(ranges_m)[front])) if front.any() else math.inf
    stopped = vc > 0 and nearest < stop_distance
    if stopped:
        vc = 0.0
        reasons.append(f"obstacle {nearest:.2f} m ahead (< {stop_distance:.2f} m): forward stop")
    return ShieldResult(vc, wc, stopped, "; ".join(reasons))
