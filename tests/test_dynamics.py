import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.sim import dynamics
from jaxnav.sim.dynamics import action_table, normalized_action
from tests.numpy_reference import unicycle_ref

# jitted (one compile per shape and mode) rather than run op by op, which costs more
integrate = jax.jit(dynamics.integrate, static_argnames="kind")
command_from_action = jax.jit(dynamics.command_from_action, static_argnames=("kind", "actions"))
limit_acceleration = jax.jit(dynamics.limit_acceleration, static_argnames="kind")


@pytest.mark.parametrize(
    "v,w", [(0.22, 0.0), (0.22, 2.84), (0.2, -1.3), (-0.1, 0.5), (0.5, 1e-7), (0.0, 2.0)]
)
def test_arc_integration_matches_closed_form(v, w):
    pos, th = jnp.array([[1.0, -2.0]]), jnp.array([0.7])
    p1, th1 = integrate(pos, th, jnp.array([[v, w]]), "diff", jnp.float32(0.25))
    x, y, t = unicycle_ref(1.0, -2.0, 0.7, v, w, 0.25)
    np.testing.assert_allclose(np.asarray(p1[0]), [x, y], atol=1e-6)
    np.testing.assert_allclose(float(th1[0]), t, atol=1e-6)


def test_full_circle_returns_home():
    # omega * T = 2 pi: 8 exact arc steps close the circle
    pos, th = jnp.array([[0.0, 0.0]]), jnp.array([0.0])
    vel = jnp.array([[1.0, 2 * math.pi / 8 / 0.5]])
    for _ in range(8):
        pos, th = integrate(pos, th, vel, "diff", jnp.float32(0.5))
    np.testing.assert_allclose(np.asarray(pos[0]), [0.0, 0.0], atol=1e-5)


def test_holonomic_moves_in_body_frame():
    p1, th1 = integrate(
        jnp.zeros((1, 2)),
        jnp.array([math.pi / 2]),
        jnp.array([[1.0, 0.0]]),
        "holonomic",
        jnp.float32(0.5),
    )
    np.testing.assert_allclose(np.asarray(p1[0]), [0.0, 0.5], atol=1e-6)
    assert float(th1[0]) == pytest.approx(math.pi / 2)


def test_continuous_mapping_is_affine_without_dead_zone():
    max_v, min_v, max_w = jnp.array([0.22, 0.22, 0.22]), jnp.float32(0.0), jnp.float32(2.84)
    norm = jnp.array([[-1.0, -1.0], [0.0, 0.5], [1.0, 1.0]])
    cmd = np.asarray(command_from_action(norm, "diff", "continuous", max_v, min_v, max_w))
    np.testing.assert_allclose(cmd, [[0.0, -2.84], [0.11, 1.42], [0.22, 2.84]], atol=1e-6)


def test_discrete_tables():
    t5 = action_table("diff", "discrete5")
    norm = normalized_action(jnp.arange(5), "discrete5", t5)
    cmd = np.asarray(
        command_from_action(
            norm, "diff", "discrete5", jnp.full(5, 0.2), jnp.float32(-0.2), jnp.float32(2.0)
        )
    )
    np.testing.assert_allclose(cmd, [[0, 0], [0.2, 0], [0, 2.0], [0, -2.0], [-0.2, 0]], atol=1e-6)
    # forward-only robots clip "backward" to a stop
    cmd0 = command_from_action(
        norm, "diff", "discrete5", jnp.full(5, 0.2), jnp.float32(0.0), jnp.float32(2.0)
    )
    assert float(cmd0[4, 0]) == 0.0
    assert action_table("diff", "discrete11").shape == (11, 2)
    h11 = np.asarray(action_table("holonomic", "discrete11"))
    np.testing.assert_allclose(np.linalg.norm(h11[1:6], axis=-1), 1.0, atol=1e-6)


def test_holonomic_speed_capped_by_norm():
    cmd = command_from_action(
        jnp.array([[1.0, 1.0]]),
        "holonomic",
        "continuous",
        jnp.array([1.5]),
        jnp.float32(0),
        jnp.float32(1),
    )
    assert float(jnp.linalg.norm(cmd)) == pytest.approx(1.5, rel=1e-5)


def test_acceleration_limits():
    vel = jnp.array([[0.0, 0.0]])
    got = limit_acceleration(
        vel, jnp.array([[1.0, -5.0]]), "diff", jnp.float32(0.1), jnp.float32(2.5), jnp.float32(3.2)
    )
    np.testing.assert_allclose(np.asarray(got), [[0.25, -0.32]], atol=1e-6)
    got_h = limit_acceleration(
        vel,
        jnp.array([[3.0, 4.0]]),
        "holonomic",
        jnp.float32(0.1),
        jnp.float32(10.0),
        jnp.float32(0.0),
    )
    np.testing.assert_allclose(np.asarray(got_h), [[0.6, 0.8]], atol=1e-6)
