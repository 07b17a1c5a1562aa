import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.sim.reward import REWARD_PRESETS, TERMS, preset_weights, reward_terms


def _terms(
    reached=False,
    collided=False,
    prev=2.0,
    dist=1.9,
    omega=1.0,
    prev_omega=1.0,
    speed=0.0,
    gap=1.0,
    active=True,
    radius=1.0,
):
    a = lambda x: jnp.array([x])
    return np.asarray(
        reward_terms(
            a(reached),
            a(collided),
            a(prev),
            a(dist),
            a(omega),
            a(prev_omega),
            a(speed),
            a(gap),
            a(active),
            jnp.float32(0.2),
            jnp.float32(radius),
        )
    )[0]


def _reward(preset, **kw):
    return float(np.dot(_terms(**kw), preset_weights(preset)))


def test_turtlebot3_preset():
    # -0.05 * 1.9 m - 0.01 * |1.0 rad/s|
    assert _reward("turtlebot3") == pytest.approx(-0.05 * 1.9 - 0.01)
    assert _reward("turtlebot3", reached=True) == pytest.approx(50 - 0.095 - 0.01)
    assert _reward("turtlebot3", collided=True) == pytest.approx(-100 - 0.095 - 0.01)


def test_progress_preset():
    assert _reward("progress") == pytest.approx(0.5 * 0.1, abs=1e-6)
    assert _reward("progress", prev=1.0, dist=1.2) == pytest.approx(-0.1, abs=1e-6)
    assert _reward("progress", reached=True) == pytest.approx(10.05, abs=1e-5)
    assert _reward("progress", collided=True) == pytest.approx(-4.95, abs=1e-5)


def test_cadrl_preset():
    assert _reward("cadrl") == 0.0
    # CADRL: -0.1 + gap / 2 below 0.2 m
    assert _reward("cadrl", gap=0.1) == pytest.approx(-0.1 + 0.05)
    assert _reward("cadrl", reached=True) == pytest.approx(1.0)
    assert _reward("cadrl", collided=True, gap=0.0) == pytest.approx(-0.25 - 0.1)


def test_long2018_preset():
    assert _reward("long2018", omega=0.5) == pytest.approx(2.5 * 0.1, abs=1e-6)
    assert _reward("long2018", omega=-1.0) == pytest.approx(0.25 - 0.1, abs=1e-6)
    assert _reward("long2018", reached=True, omega=0.0) == pytest.approx(15.25, abs=1e-5)


def test_angular_change_is_the_turn_rate_step():
    # omega 1.0 -> -1.5 rad/s is a change of 2.5 rad/s; no change, no term
    k = TERMS.index("angular_change")
    assert _terms(omega=-1.5, prev_omega=1.0)[k] == pytest.approx(2.5)
    assert _terms(omega=0.3, prev_omega=0.3)[k] == 0.0
    w = preset_weights("progress", {"angular_change": -0.02})
    assert float(np.dot(_terms(omega=-1.5), w)) == pytest.approx(0.05 - 0.02 * 2.5, abs=1e-6)


def test_centripetal_is_speed_times_turn_rate():
    # an arc at 0.2 m/s and -1.5 rad/s: 0.3 m/s^2 sideways; turning in place is free
    k = TERMS.index("centripetal")
    assert _terms(omega=-1.5, speed=0.2)[k] == pytest.approx(0.3)
    assert _terms(omega=2.0, speed=0.0)[k] == 0.0
    assert _terms(omega=0.0, speed=0.22)[k] == 0.0


def test_inactive_agents_get_nothing_and_overrides_apply():
    assert not _terms(active=False).any()
    w = preset_weights("progress", {"step": -0.01})
    assert w[TERMS.index("step")] == pytest.approx(-0.01)
    assert set(REWARD_PRESETS) == {"turtlebot3", "progress", "cadrl", "long2018"}


def test_approach_is_progress_clipped_to_the_goal_disc():
    # radius 1 m: 2.0 -> 1.9 m is outside (0); 1.2 -> 0.7 m counts only inside (0.3 m);
    # 0.9 -> 0.6 m counts whole; moving away inside is negative
    k = TERMS.index("approach")
    assert _terms(prev=2.0, dist=1.9)[k] == 0.0
    assert _terms(prev=1.2, dist=0.7)[k] == pytest.approx(0.3, abs=1e-6)
    assert _terms(prev=0.9, dist=0.6)[k] == pytest.approx(0.3, abs=1e-6)
    assert _terms(prev=0.6, dist=0.9)[k] == pytest.approx(-0.3, abs=1e-6)
    assert _terms(prev=1.2, dist=0.7, radius=2.0)[k] == pytest.approx(0.5, abs=1e-6)
    # a potential: the terms of a there-and-back path sum to zero
    path = [2.5, 1.5, 0.5, 1.0, 3.0]
    assert sum(_terms(prev=a, dist=b)[k] for a, b in zip(path, path[1:])) == pytest.approx(
        0.0, abs=1e-6
    )
