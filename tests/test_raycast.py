import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.sim import beam_offsets, cast_rays
from tests.numpy_reference import cast_rays_ref

cast = jax.jit(cast_rays)


def _scene(rng, s=6, c=5, far=0.0):
    segs = rng.uniform(-3, 3, (s, 4)) + far
    circ = np.concatenate([rng.uniform(-3, 3, (c, 2)) + far, rng.uniform(0.1, 0.8, (c, 1))], -1)
    return segs.astype(np.float32), circ.astype(np.float32)


@pytest.mark.parametrize("seed", range(8))
def test_random_scenes_match_float64_reference(seed):
    rng = np.random.default_rng(seed)
    segs, circ = _scene(rng)
    origin = rng.uniform(-3, 3, 2).astype(np.float32)
    angles = rng.uniform(-math.pi, math.pi, 64).astype(np.float32)
    got = np.asarray(cast(origin, angles, jnp.asarray(segs), jnp.asarray(circ), 5.0))
    want = cast_rays_ref(origin, angles, segs, circ, 5.0)
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_far_from_origin_stays_exact():
    # the whole scene 1 km away: relative computation keeps float32 precise
    rng = np.random.default_rng(1)
    segs, circ = _scene(rng, far=1000.0)
    origin = (rng.uniform(-3, 3, 2) + 1000.0).astype(np.float32)
    angles = np.linspace(-math.pi, math.pi, 90, endpoint=False).astype(np.float32)
    got = np.asarray(cast(origin, angles, jnp.asarray(segs), jnp.asarray(circ), 5.0))
    want = cast_rays_ref(origin.astype(np.float64), angles, segs, circ, 5.0)
    np.testing.assert_allclose(got, want, atol=2e-3)


def test_hand_computed_hits():
    segs = jnp.array([[2.0, -1.0, 2.0, 1.0]])  # vertical wall at x = 2
    circ = jnp.array([[0.0, 3.0, 1.0]])  # circle centred (0, 3), r = 1
    angles = jnp.array([0.0, math.pi / 2, math.pi, math.atan2(0.5, 2.0), math.pi / 4])
    got = np.asarray(cast(jnp.zeros(2), angles, segs, circ, 10.0))
    np.testing.assert_allclose(got, [2.0, 2.0, 10.0, math.sqrt(4.25), 10.0], atol=1e-5)


def test_rays_through_segment_endpoints_hit():
    # two walls sharing the vertex (2, 0); rays aimed exactly at vertices
    segs = jnp.array([[2.0, 0.0, 2.0, 2.0], [2.0, 0.0, 4.0, 0.0]])
    angles = jnp.array([0.0, math.atan2(2.0, 2.0)])
    got = np.asarray(cast(jnp.zeros(2), angles, segs, jnp.zeros((0, 3)), 10.0))
    np.testing.assert_allclose(got, [2.0, math.sqrt(8.0)], atol=1e-5)


def test_grazing_ray_touches_circle():
    circ = jnp.array([[2.0, 1.0, 1.0]])  # the ray along +x is tangent to it at (2, 0)
    got = cast(jnp.zeros(2), jnp.array([0.0]), jnp.zeros((0, 4)), circ, 10.0)
    np.testing.assert_allclose(np.asarray(got), [2.0], atol=1e-5)
    miss = cast(jnp.array([0.0, -1e-3]), jnp.array([0.0]), jnp.zeros((0, 4)), circ, 10.0)
    np.testing.assert_allclose(np.asarray(miss), [10.0])


def test_collinear_ray_hits_nearest_point():
    segs = jnp.array([[1.0, 0.0, 3.0, 0.0]])
    got = cast(jnp.zeros(2), jnp.array([0.0, math.pi]), segs, jnp.zeros((0, 3)), 10.0)
    np.testing.assert_allclose(np.asarray(got), [1.0, 10.0], atol=1e-6)


def test_masks_and_inside_circle_and_max_range():
    segs = jnp.array([[1.0, -1.0, 1.0, 1.0]])
    circ = jnp.array([[0.0, 0.0, 0.5], [3.0, 0.0, 0.5]])
    ang = jnp.array([0.0, 1.0, 2.0])
    inside = cast(jnp.zeros(2), ang, segs, circ, 10.0)
    np.testing.assert_allclose(np.asarray(inside), 0.0)
    masked = cast(
        jnp.zeros(2), ang[:1], segs, circ, 10.0, jnp.array([False]), jnp.array([False, True])
    )
    np.testing.assert_allclose(np.asarray(masked), [2.5], atol=1e-6)
    nothing = cast(
        jnp.zeros(2), ang[:1], segs, circ, 2.0, jnp.array([False]), jnp.array([False, True])
    )
    np.testing.assert_allclose(np.asarray(nothing), [2.0])


def test_vmap_over_origins_and_scenes():
    rng = np.random.default_rng(3)
    scenes = [_scene(rng, 3, 2) for _ in range(4)]
    segs = jnp.asarray(np.stack([s for s, _ in scenes]))
    circ = jnp.asarray(np.stack([c for _, c in scenes]))
    origins = jnp.asarray(rng.uniform(-3, 3, (4, 2)), jnp.float32)
    angles = jnp.linspace(-math.pi, math.pi, 16)
    got = jax.jit(jax.vmap(cast_rays, (0, None, 0, 0, None)))(origins, angles, segs, circ, 5.0)
    for i in range(4):
        want = cast_rays_ref(
            np.asarray(origins[i]), np.asarray(angles), scenes[i][0], scenes[i][1], 5.0
        )
        np.testing.assert_allclose(np.asarray(got[i]), want, atol=2e-5)


def test_beam_offsets_layout():
    full = np.asarray(beam_offsets(4, jnp.float32(2 * math.pi)))
    np.testing.assert_allclose(full, [-math.pi, -math.pi / 2, 0.0, math.pi / 2], atol=1e-6)
    fan = np.asarray(beam_offsets(3, jnp.float32(math.pi)))
    np.testing.assert_allclose(fan, [-math.pi / 2, 0.0, math.pi / 2], atol=1e-6)
    np.testing.assert_allclose(np.asarray(beam_offsets(1, jnp.float32(1.0))), [0.0])


def _box_edges_np(boxes):
    x0, y0, x1, y1 = boxes.T
    return np.stack(
        [
            np.stack([x0, y0, x1, y0], -1),
            np.stack([x1, y0, x1, y1], -1),
            np.stack([x1, y1, x0, y1], -1),
            np.stack([x0, y1, x0, y0], -1),
        ],
        1,
    ).reshape(-1, 4)


@pytest.mark.parametrize("seed", range(4))
def test_boxes_match_their_edges_as_walls_in_the_reference(seed):
    # a ray from outside meets a solid box where it meets the box's 4 edges; inside: 0
    rng = np.random.default_rng(100 + seed)
    lo = rng.uniform(-3, 2, (6, 2))
    boxes = np.concatenate([lo, lo + rng.uniform(0.2, 1.5, (6, 2))], -1).astype(np.float32)
    segs, circ = _scene(rng, s=3, c=2)
    origin = rng.uniform(-3, 3, 2).astype(np.float32)
    angles = rng.uniform(-math.pi, math.pi, 64).astype(np.float32)
    mask = np.array([True, True, True, True, True, False])
    got = np.asarray(
        cast(origin, angles, segs, circ, 5.0, None, None, jnp.asarray(boxes), jnp.asarray(mask))
    )
    inside = ((origin >= boxes[mask, :2]) & (origin <= boxes[mask, 2:])).all(-1).any()
    if inside:
        np.testing.assert_array_equal(got, 0.0)
    else:
        edges = np.concatenate([segs, _box_edges_np(boxes[mask])])
        want = cast_rays_ref(origin, angles, edges, circ, 5.0)
        np.testing.assert_allclose(got, want, atol=2e-5)


def test_box_hand_computed_corner_and_grazing_hits():
    box = jnp.array([[2.0, -1.0, 3.0, 1.0]])  # x in [2, 3], y in [-1, 1]

    def boxes_only(origin, angles):
        no_segs, no_circles = jnp.zeros((0, 4)), jnp.zeros((0, 3))
        return np.asarray(
            cast(
                jnp.asarray(origin), jnp.asarray(angles), no_segs, no_circles, 10.0, None, None, box
            )
        )

    # straight at the face, through the corner (2, 1), away; then along the bottom edge's
    # line from (0, -1) (grazing: a hit at the edge's near end, like a collinear wall),
    # and straight up into the bottom face
    got = boxes_only([0.0, 0.0], [0.0, math.atan2(1.0, 2.0), math.pi])
    np.testing.assert_allclose(got, [2.0, math.sqrt(5.0), 10.0], atol=1e-5)
    np.testing.assert_allclose(boxes_only([0.0, -1.0], [0.0]), [2.0], atol=1e-6)
    np.testing.assert_allclose(boxes_only([2.5, -3.0], [math.pi / 2]), [2.0], atol=1e-5)
