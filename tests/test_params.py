"""EnvParams from the config: one generic step, grouped like the config."""

import jax.numpy as jnp
import pytest

import jaxnav
from jaxnav.sim.params import env_params, get_path, latency_steps, replace_path
from jaxnav.wrappers.realism import RANDOMIZABLE


def test_groups_mirror_the_config_sections_with_the_preset_under_overrides():
    cfg = jaxnav.load_config(
        "ppo.yaml",
        [
            "env.robot.max_w=1.5",
            "env.lidar.max_range=6",
            "env.safety.stop_distance=0.3",
            "env.sensors.act_latency=[0.08,0.4]",
            "env.scenario.num_circles=[1,3]",
        ],
    )
    p = env_params(cfg.env)
    assert float(p.robot.max_w) == 1.5  # overridden
    assert float(p.robot.max_v[1]) == pytest.approx(0.22)  # the burger preset's
    assert float(p.lidar.max_range) == 6.0
    assert float(p.safety.stop_distance) == pytest.approx(0.3)
    assert p.sensors.act_delay.tolist() == [1, 2]  # 80 ms -> 1 step, 400 ms -> 2 at 0.2 s
    assert p.scenario.num_circles.dtype == jnp.int32 and p.scenario.arena.dtype == jnp.float32
    assert p.max_steps.dtype == jnp.int32


def test_latency_rounds_up_to_whole_steps():
    assert [latency_steps(t, 0.2) for t in (0.0, 0.08, 0.2, 0.4, 0.41)] == [0, 1, 1, 2, 3]


def test_every_randomizable_name_is_a_scalar_field():
    p = env_params(jaxnav.load_config("ppo.yaml").env)
    for name, path in RANDOMIZABLE.items():
        assert jnp.ndim(get_path(p, path)) == 0, name
    q = replace_path(p, "robot.max_w", jnp.float32(9.0))
    assert float(q.robot.max_w) == 9.0 and float(p.robot.max_w) != 9.0
