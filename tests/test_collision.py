import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.sim.collision import (
    KIND_AGENT,
    KIND_BOUNDS,
    KIND_NONE,
    KIND_PEDESTRIAN,
    KIND_PILLAR,
    KIND_WALL,
    swept_collision,
)
from jaxnav.sim.types import World


def _world(segs=None, circs=None):
    segs = jnp.zeros((0, 4)) if segs is None else jnp.asarray(segs, jnp.float32)
    circs = jnp.zeros((0, 3)) if circs is None else jnp.asarray(circs, jnp.float32)
    return World(
        segs,
        jnp.ones(segs.shape[0], bool),
        circs,
        jnp.ones(circs.shape[0], bool),
        jnp.array([-10.0, -10.0, 10.0, 10.0]),
    )


# jitted once per argument shape: one compile costs less than running it op by op
_swept_collision = jax.jit(swept_collision)


def _kinds(p0, p1, radius, world, ped=None):
    ped = ped or (jnp.zeros((0, 2)), jnp.zeros((0, 2)), jnp.zeros((0,)), jnp.zeros((0,), bool))
    return np.asarray(
        _swept_collision(
            jnp.asarray(p0, jnp.float32),
            jnp.asarray(p1, jnp.float32),
            jnp.asarray(radius, jnp.float32),
            world,
            *ped,
        )
    )


def test_fast_robot_cannot_tunnel_through_thin_wall():
    world = _world([[1.0, -1.0, 1.0, 1.0]])
    # both endpoints 0.5 m from the wall, radius 0.1: a per-frame check sees nothing
    assert _kinds([[0.5, 0.0]], [[1.5, 0.0]], [0.1], world)[0] == KIND_WALL
    assert _kinds([[0.5, 0.0]], [[0.8, 0.0]], [0.1], world)[0] == KIND_NONE
    assert _kinds([[0.5, 0.0]], [[0.85, 0.0]], [0.2], world)[0] == KIND_WALL  # touches


def test_pillar_crossed_between_frames():
    world = _world(circs=[[1.0, 0.0, 0.05]])
    assert _kinds([[0.0, 0.0]], [[2.0, 0.0]], [0.1], world)[0] == KIND_PILLAR
    assert _kinds([[0.0, 0.5]], [[2.0, 0.5]], [0.1], world)[0] == KIND_NONE


def test_robots_swapping_through_each_other():
    world = _world()
    # each jumps over the other's start and end: only relative motion catches it
    k = _kinds([[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [0.0, 0.0]], [0.1, 0.1], world)
    assert (k == KIND_AGENT).all()
    # moving in parallel 1 m apart never touch
    k = _kinds([[0.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [1.0, 1.0]], [0.1, 0.1], world)
    assert (k == KIND_NONE).all()
    # following in a line at the same speed stays 0.5 m apart
    k = _kinds([[0.0, 0.0], [0.5, 0.0]], [[1.0, 0.0], [1.5, 0.0]], [0.2, 0.2], world)
    assert (k == KIND_NONE).all()


def test_pedestrian_and_bounds():
    world = _world()
    ped = (jnp.array([[1.0, 1.0]]), jnp.array([[1.0, -1.0]]), jnp.array([0.2]), jnp.array([True]))
    assert _kinds([[0.0, 0.0]], [[2.0, 0.0]], [0.1], world, ped)[0] == KIND_PEDESTRIAN
    masked = (*ped[:3], jnp.array([False]))
    assert _kinds([[0.0, 0.0]], [[2.0, 0.0]], [0.1], world, masked)[0] == KIND_NONE
    assert _kinds([[9.8, 0.0]], [[9.95, 0.0]], [0.1], world)[0] == KIND_BOUNDS


def test_masked_wall_ignored():
    w = _world([[1.0, -1.0, 1.0, 1.0]])
    w = w.replace(segment_mask=jnp.array([False]))
    assert _kinds([[0.5, 0.0]], [[1.5, 0.0]], [0.1], w)[0] == KIND_NONE


def test_boxes_collide_as_walls_even_when_crossed_between_frames():
    box = jnp.array([[1.0, -0.5, 1.2, 0.5]])  # a thin solid block
    world = _world().replace(boxes=box, box_mask=jnp.array([True]))
    # tunnelling through it in one step; stopping 5 cm short of it; passing just above it
    for p1, want in (([2.0, 0.0], KIND_WALL), ([0.85, 0.0], KIND_NONE)):
        assert _kinds([[0.0, 0.0]], [p1], [0.1], world)[0] == want
    assert _kinds([[0.0, 0.65]], [[2.0, 0.65]], [0.1], world)[0] == KIND_NONE  # 5 cm above
    assert _kinds([[0.0, 0.55]], [[2.0, 0.55]], [0.1], world)[0] == KIND_WALL  # 5 cm into it
    masked = world.replace(box_mask=jnp.array([False]))
    assert _kinds([[0.0, 0.0]], [[2.0, 0.0]], [0.1], masked)[0] == KIND_NONE
