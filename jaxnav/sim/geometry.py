"""Small planar geometry helpers (all broadcast over leading axes)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def cross(a: jax.Array, b: jax.Array) -> jax.Array:
    """z-component of the 2D cross product. a, b: (..., 2) -> (...)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def norm(v: jax.Array) -> jax.Array:
    """Euclidean norm over the last axis (..., 2) -> (...). Plain sqrt of the sum of
    squares: on CPU several times cheaper than jnp.linalg.norm on the hot path."""
    return jnp.sqrt(jnp.sum(v * v, axis=-1))


def rotate(v: jax.Array, angle: jax.Array) -> jax.Array:
    """Rotate (..., 2) vectors counter-clockwise by ``angle`` (...)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def to_frame(v: jax.Array, angle: jax.Array) -> jax.Array:
    """World-frame (..., 2) vectors expressed in a frame rotated by ``angle``."""
    return rotate(v, -angle)


def point_segment_distance_sq(p: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array:
    """Squared distance from points p to segments a-b. All (..., 2) -> (...)."""
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    apx, apy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    denom = abx * abx + aby * aby
    t = (apx * abx + apy * aby) / jnp.where(denom > 0, denom, 1.0)
    t = jnp.clip(jnp.where(denom > 0, t, 0.0), 0.0, 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return dx * dx + dy * dy


def box_edges(boxes: jax.Array) -> jax.Array:
    """(..., 4, 4) the 4 edges ``x0, y0, x1, y1`` (counter-clockwise) of axis-aligned
    boxes (..., 4) ``xmin, ymin, xmax, ymax``."""
    x0, y0, x1, y1 = (boxes[..., k] for k in range(4))
    return jnp.stack(
        [
            jnp.stack([x0, y0, x1, y0], -1),
            jnp.stack([x1, y0, x1, y1], -1),
            jnp.stack([x1, y1, x0, y1], -1),
            jnp.stack([x0, y1, x0, y0], -1),
        ],
        axis=-2,
    )


def box_distance(p: jax.Array, boxes: jax.Array) -> jax.Array:
    """Distance from points p (..., 2) to solid boxes (..., 4); 0 inside."""
    q = jnp.clip(p, boxes[..., 0:2], boxes[..., 2:4])
    return norm(p - q)


def segment_closest_point(p: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array:
    """The point of segment a-b closest to p. All (..., 2) -> (..., 2)."""
    ab, ap = b - a, p - a
    denom = jnp.sum(ab * ab, -1)
    t = jnp.sum(ap * ab, -1) / jnp.where(denom > 0, denom, 1.0)
    t = jnp.clip(jnp.where(denom > 0, t, 0.0), 0.0, 1.0)
    return a + t[..., None] * ab


def point_segment_distance(p: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array:
    """Distance from points p to segments a-b. All (..., 2) -> (...)."""
    return jnp.sqrt(point_segment_distance_sq(p, a, b))


def segments_intersect(a0: jax.Array, a1: jax.Array, b0: jax.Array, b1: jax.Array) -> jax.Array:
    """True where the closed segments a0-a1 and b0-b1 properly cross (..., 2) -> (...)."""
    da, db = a1 - a0, b1 - b0
    denom = cross(da, db)
    diff = b0 - a0
    safe = jnp.where(denom != 0, denom, 1.0)
    t = cross(diff, db) / safe
    u = cross(diff, da) / safe
    return (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)


def segment_segment_distance_sq(
    a0: jax.Array, a1: jax.Array, b0: jax.Array, b1: jax.Array
) -> jax.Array:
    """Squared minimum distance between segments a0-a1 and b0-b1 (..., 2) -> (...)."""
    d = jnp.minimum(
        jnp.minimum(point_segment_distance_sq(a0, b0, b1), point_segment_distance_sq(a1, b0, b1)),
        jnp.minimum(point_segment_distance_sq(b0, a0, a1), point_segment_distance_sq(b1, a0, a1)),
    )
    return jnp.where(segments_intersect(a0, a1, b0, b1), 0.0, d)
