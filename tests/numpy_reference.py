"""Independent float64 NumPy references (written plainly, loop by loop) for the tests."""

from __future__ import annotations

import math

import numpy as np


def ray_segment(o, ang, seg):
    """Distance along a ray to a segment by solving the 2x2 system; None if missed."""
    d = np.array([math.cos(ang), math.sin(ang)])
    a, b = np.array(seg[:2], float), np.array(seg[2:], float)
    e = b - a
    m = np.array([[d[0], -e[0]], [d[1], -e[1]]])
    if abs(np.linalg.det(m)) < 1e-14:
        # parallel: hit only if collinear, at the nearest point ahead
        rel = a - o
        if abs(rel[0] * d[1] - rel[1] * d[0]) > 1e-12:
            return None
        ta, tb = np.dot(a - o, d), np.dot(b - o, d)
        if max(ta, tb) < 0:
            return None
        return max(min(ta, tb), 0.0)
    t, u = np.linalg.solve(m, a - o)
    if t >= 0 and -1e-12 <= u <= 1 + 1e-12:
        return float(t)
    return None


def ray_circle(o, ang, circ):
    d = np.array([math.cos(ang), math.sin(ang)])
    c, r = np.array(circ[:2], float), float(circ[2])
    f = o - c
    if np.dot(f, f) <= r * r:
        return 0.0
    b = 2 * np.dot(f, d)
    cc = np.dot(f, f) - r * r
    disc = b * b - 4 * cc
    if disc < 0:
        return None
    t = (-b - math.sqrt(disc)) / 2
    return t if t >= 0 else None


def cast_rays_ref(origin, angles, segments, circles, max_range, seg_mask=None, circ_mask=None):
    o = np.asarray(origin, float)
    out = []
    for ang in np.asarray(angles, float):
        best = max_range
        for j, s in enumerate(segments):
            if seg_mask is not None and not seg_mask[j]:
                continue
            t = ray_segment(o, ang, s)
            if t is not None:
                best = min(best, t)
        for j, c in enumerate(circles):
            if circ_mask is not None and not circ_mask[j]:
                continue
            t = ray_circle(o, ang, c)
            if t is not None:
                best = min(best, t)
        out.append(best)
    return np.array(out)


def unicycle_ref(x, y, th, v, w, dt):
    """Closed-form unicycle motion over dt (the textbook v/w form)."""
    if abs(w) < 1e-12:
        return x + v * dt * math.cos(th), y + v * dt * math.sin(th), th
    r = v / w
    return (
        x + r * (math.sin(th + w * dt) - math.sin(th)),
        y - r * (math.cos(th + w * dt) - math.cos(th)),
        th + w * dt,
    )
