"""Closed-form lidar: rays against wall segments, circles and solid axis-aligned boxes
(slab test), min-reduced per ray.

Everything is computed relative to the ray origin, so float32 keeps millimetre
precision near the robot however far the world is from (0, 0).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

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


def _segment_t(dx: jax.Array, dy: jax.Array, seg: jax.Array) -> jax.Array:
    """Distance along rays (dx, dy) (R,) from the origin to one segment (4,) given
    relative to the origin; inf where missed."""
    ax, ay = seg[0], seg[1]
    ex, ey = seg[2] - seg[0], seg[3] - seg[1]
    denom = dx * ey - dy * ex  # cross(d, e)
    parallel = denom == 0
    # t = cross(a, e) / denom, u = cross(a, d) / denom; the hit test runs on the
    # numerators scaled by sign(denom), so only t costs a division
    sign = jnp.where(denom < 0, -1.0, 1.0)
    mag = denom * sign
    tn = (ax * ey - ay * ex) * sign
    un = (ax * dy - ay * dx) * sign
    hit = (~parallel) & (tn >= 0) & (un >= -_SEG_EPS * mag) & (un <= (1 + _SEG_EPS) * mag)
    t = tn / jnp.where(parallel, 1.0, mag)
    # A ray lying along a segment hits its nearest point (0 if the origin is on it).
    ta = ax * dx + ay * dy
    tb = seg[2] * dx + seg[3] * dy
    collinear = parallel & (ax * dy - ay * dx == 0) & (jnp.maximum(ta, tb) >= 0)
    t_col = jnp.maximum(jnp.minimum(ta, tb), 0.0)
    return jnp.where(hit, t, jnp.where(collinear, t_col, jnp.inf))


def _circle_t(dx: jax.Array, dy: jax.Array, circle: jax.Array) -> jax.Array:
    """Distance along rays (R,) to one circle boundary (3,) centred relative to the
    origin; 0 if the origin is inside, inf where missed."""
    cx, cy, r = circle[0], circle[1], circle[2]
    b = cx * dx + cy * dy  # projection of the centre on the ray
    px, py = cx - b * dx, cy - b * dy
    h2 = r * r - (px * px + py * py)  # squared half-chord; < 0: the ray misses
    t_near = b - jnp.sqrt(jnp.maximum(h2, 0.0))
    inside = cx * cx + cy * cy <= r * r
    hit = (h2 >= 0) & (t_near >= 0)
    return jnp.where(inside, 0.0, jnp.where(hit, t_near, jnp.inf))


def _box_t(inv_dx: jax.Array, inv_dy: jax.Array, box: jax.Array) -> jax.Array:
    """Distance along rays with inverse directions (R,) to one solid box (4,) given
    relative to the origin (slab method: no division, no square root); 0 if the origin
    is inside, inf where missed."""
    tx0, tx1 = box[0] * inv_dx, box[2] * inv_dx
    ty0, ty1 = box[1] * inv_dy, box[3] * inv_dy
    near = jnp.maximum(jnp.minimum(tx0, tx1), jnp.minimum(ty0, ty1))
    far = jnp.minimum(jnp.maximum(tx0, tx1), jnp.maximum(ty0, ty1))
    # a ray through a corner must hit despite rounding (as for segment joints)
    hit = (near <= far + _SEG_EPS) & (far >= 0)
    return jnp.where(hit, jnp.maximum(near, 0.0), jnp.inf)


def cast_rays(
    origin: jax.Array,
    angles: jax.Array,
    segments: jax.Array,
    circles: jax.Array,
    max_range: jax.Array | float,
    segment_mask: jax.Array | None = None,
    circle_mask: jax.Array | None = None,
    boxes: jax.Array | None = None,
    box_mask: jax.Array | None = None,
) -> jax.Array:
    """Distance along each ray to the nearest wall segment, circle or box.

    Args:
        origin: (2,) ray origin (m).
        angles: (R,) world-frame ray angles (rad).
        segments: (S, 4) segments ``x0, y0, x1, y1`` (m).
        circles: (C, 3) circles ``cx, cy, r`` (m).
        max_range: returned where nothing is hit within it (m).
        segment_mask, circle_mask: (S,), (C,) bool; False entries are ignored.
        boxes: (K, 4) solid axis-aligned boxes ``xmin, ymin, xmax, ymax`` (m), optional;
            box_mask (K,) bool.

    Returns:
        (R,) float32 ranges in [0, max_range]: the smallest t >= 0 where the ray meets an
        unmasked segment, circle or box boundary; 0 on every ray if the origin is inside
        a circle or box; ``max_range`` if there is no hit or the hit is beyond it.
    """
    angles = jnp.asarray(angles, jnp.float32)
    return cast_rays_along(
        origin,
        jnp.cos(angles),
        jnp.sin(angles),
        segments,
        circles,
        max_range,
        segment_mask,
        circle_mask,
        boxes,
        box_mask,
    )


def cast_rays_along(
    origin: jax.Array,
    dx: jax.Array,
    dy: jax.Array,
    segments: jax.Array,
    circles: jax.Array,
    max_range: jax.Array | float,
    segment_mask: jax.Array | None = None,
    circle_mask: jax.Array | None = None,
    boxes: jax.Array | None = None,
    box_mask: jax.Array | None = None,
) -> jax.Array:
    """:func:`cast_rays` with the rays given as unit directions ``(dx, dy)`` (R,) each,
    e.g. a lidar's fixed beam directions rotated by the heading (two multiplies per beam
    instead of a sine and a cosine)."""
    origin = jnp.asarray(origin, jnp.float32)
    best = jnp.full(dx.shape, jnp.asarray(max_range, jnp.float32))
    # A scan over primitives carrying the running minimum (R,): every step is one fused
    # elementwise pass over the rays (and, under vmap, over all worlds), about 10x
    # faster on CPU than materializing the (R, S) hit matrix and reducing it.
    if segments.shape[0] > 0:
        rel = jnp.asarray(segments, jnp.float32) - jnp.tile(origin, 2)
        mask = jnp.ones(rel.shape[:1], bool) if segment_mask is None else segment_mask

        def seg_body(best, x):
            seg, m = x
            return jnp.where(m, jnp.minimum(best, _segment_t(dx, dy, seg)), best), None

        best, _ = jax.lax.scan(seg_body, best, (rel, mask))
    if circles.shape[0] > 0:
        circ = jnp.asarray(circles, jnp.float32)
        rel = jnp.concatenate([circ[:, :2] - origin, circ[:, 2:]], axis=-1)
        mask = jnp.ones(rel.shape[:1], bool) if circle_mask is None else circle_mask

        def circ_body(best, x):
            c, m = x
            return jnp.where(m, jnp.minimum(best, _circle_t(dx, dy, c)), best), None

        best, _ = jax.lax.scan(circ_body, best, (rel, mask))
    if boxes is not None and boxes.shape[0] > 0:
        # inverse directions once per ray; an axis-parallel ray gets a huge finite one so
        # that 0 * inv stays 0 (a ray along a box edge then grazes it: a hit, as for walls)
        tiny = jnp.float32(1e-30)
        inv_dx = 1.0 / jnp.where(jnp.abs(dx) < tiny, tiny, dx)
        inv_dy = 1.0 / jnp.where(jnp.abs(dy) < tiny, tiny, dy)
        rel = jnp.asarray(boxes, jnp.float32) - jnp.tile(origin, 2)
        mask = jnp.ones(rel.shape[:1], bool) if box_mask is None else box_mask

        def box_body(best, x):
            b, m = x
            return jnp.where(m, jnp.minimum(best, _box_t(inv_dx, inv_dy, b)), best), None

        best, _ = jax.lax.scan(box_body, best, (rel, mask))
    return best
