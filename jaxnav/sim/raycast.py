"""Closed-form lidar: ray/segment and ray/circle intersection, min-reduced per ray.

Everything is computed relative to the ray origin, so float32 keeps millimetre
precision near the robot however far the world is from (0, 0).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.sim.geometry import cross

# Endpoint tolerance on the segment parameter: a ray through a vertex shared by two
# walls must hit one of them despite float32 rounding ("watertight" joints).
_SEG_EPS = 1e-5


def beam_offsets(num_beams: int, fov: jax.Array) -> jax.Array:
    """Beam angles relative to the heading, (B,) radians.

    A full circle (fov = 2*pi) puts B beams ``2*pi/B`` apart starting at -pi (so the
    beam at index B/2 looks straight ahead); a partial fan spans [-fov/2, +fov/2]
    inclusive. One beam looks straight ahead.
    """
    k = jnp.arange(num_beams, dtype=jnp.float32)
    full = fov >= 2 * jnp.pi - 1e-6
    if num_beams == 1:
        return jnp.zeros((1,), jnp.float32)
    inc = jnp.where(full, fov / num_beams, fov / (num_beams - 1))
    return (-fov / 2 + k * inc).astype(jnp.float32)


def _segment_hits(origin: jax.Array, dirs: jax.Array, segments: jax.Array) -> jax.Array:
    """Distance along each ray to each segment, inf where missed. -> (R, S)."""
    a = segments[None, :, 0:2] - origin  # (1, S, 2)
    e = segments[None, :, 2:4] - segments[None, :, 0:2]  # (1, S, 2)
    d = dirs[:, None, :]  # (R, 1, 2)
    denom = cross(d, e)  # (R, S)
    parallel = denom == 0
    safe = jnp.where(parallel, 1.0, denom)
    t = cross(a, e) / safe
    u = cross(a, d) / safe
    hit = (~parallel) & (t >= 0) & (u >= -_SEG_EPS) & (u <= 1 + _SEG_EPS)
    # A ray lying along a segment hits its nearest point (0 if the origin is on it).
    ta = jnp.sum(a * d, axis=-1)
    tb = jnp.sum((a + e) * d, axis=-1)
    collinear = parallel & (cross(a, d) == 0) & (jnp.maximum(ta, tb) >= 0)
    t_col = jnp.maximum(jnp.minimum(ta, tb), 0.0)
    return jnp.where(hit, t, jnp.where(collinear, t_col, jnp.inf))


def _circle_hits(origin: jax.Array, dirs: jax.Array, circles: jax.Array) -> jax.Array:
    """Distance along each ray to each circle boundary, inf where missed. -> (R, C)."""
    c = circles[None, :, 0:2] - origin  # (1, C, 2)
    r = circles[None, :, 2]  # (1, C)
    d = dirs[:, None, :]  # (R, 1, 2)
    b = jnp.sum(c * d, axis=-1)  # (R, C) projection of the centre on the ray
    perp = c - b[..., None] * d
    h2 = r * r - jnp.sum(perp * perp, axis=-1)  # squared half-chord; < 0: the ray misses
    t_near = b - jnp.sqrt(jnp.maximum(h2, 0.0))
    inside = jnp.sum(c * c, axis=-1) <= r * r
    hit = (h2 >= 0) & (t_near >= 0)
    return jnp.where(inside, 0.0, jnp.where(hit, t_near, jnp.inf))


def cast_rays(
    origin: jax.Array,
    angles: jax.Array,
    segments: jax.Array,
    circles: jax.Array,
    max_range: jax.Array | float,
    segment_mask: jax.Array | None = None,
    circle_mask: jax.Array | None = None,
) -> jax.Array:
    """Distance along each ray to the nearest wall segment or circle.

    Args:
        origin: (2,) ray origin (m).
        angles: (R,) world-frame ray angles (rad).
        segments: (S, 4) segments ``x0, y0, x1, y1`` (m).
        circles: (C, 3) circles ``cx, cy, r`` (m).
        max_range: returned where nothing is hit within it (m).
        segment_mask, circle_mask: (S,), (C,) bool; False entries are ignored.

    Returns:
        (R,) float32 ranges in [0, max_range]: the smallest t >= 0 where the ray meets an
        unmasked segment or circle boundary; 0 on every ray if the origin is inside a
        circle; ``max_range`` if there is no hit or the hit is beyond it.
    """
    origin = jnp.asarray(origin, jnp.float32)
    angles = jnp.asarray(angles, jnp.float32)
    dirs = jnp.stack([jnp.cos(angles), jnp.sin(angles)], axis=-1)
    best = jnp.full(angles.shape, jnp.inf, jnp.float32)
    if segments.shape[0] > 0:
        ts = _segment_hits(origin, dirs, jnp.asarray(segments, jnp.float32))
        if segment_mask is not None:
            ts = jnp.where(segment_mask[None, :], ts, jnp.inf)
        best = jnp.minimum(best, jnp.min(ts, axis=-1))
    if circles.shape[0] > 0:
        tc = _circle_hits(origin, dirs, jnp.asarray(circles, jnp.float32))
        if circle_mask is not None:
            tc = jnp.where(circle_mask[None, :], tc, jnp.inf)
        best = jnp.minimum(best, jnp.min(tc, axis=-1))
    return jnp.minimum(best, jnp.asarray(max_range, jnp.float32))
