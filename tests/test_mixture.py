"""World mixtures (env.scenario.mix): validation, the draw, padding, per-entry worlds and
pedestrians, weights that move without a recompile."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.config import ConfigError, load_config
from jaxnav.scenarios.mixture import set_weights

WORLDS = 600
MIX = (
    "env.scenario.mix=["
    "{name: random-obstacles, weight: 2, max_circles: 2, num_circles: [0, 2]},"
    "{name: stage4, max_segments: 6, max_pedestrians: 2, num_pedestrians: [2, 2]},"
    "{name: stage1, max_segments: 12, weight: 0}]"
)


def _cfg(*extra):
    return load_config("smoke.yaml", [MIX, "env.lidar.num_beams=4", *extra])


@pytest.fixture(scope="module")
def mixed():
    """The mixture env, its params, reset keys and one vmapped reset of them."""
    env, params = jaxnav.make_env(_cfg().env, wrap=False)
    keys = jax.random.split(jax.random.PRNGKey(3), WORLDS)
    _, state = jax.jit(jax.vmap(env.reset, (0, None)))(keys, params)
    return env, params, keys, state


@pytest.mark.parametrize(
    "override, key",
    [
        ("env.scenario.mix=[{name: stage1}, {name: rooms, foo: 1}]", "env.scenario.mix[1].foo"),
        ("env.scenario.mix=[{name: stage1, bank_size: 4}]", "env.scenario.mix[0].bank_size"),
        ("env.scenario.mix=[{weight: 1}]", "env.scenario.mix[0].name"),
        ("env.scenario.mix=[{name: stage1, weight: -1}]", "env.scenario.mix[0].weight"),
        (
            "env.scenario.mix=[{name: stage1, num_circles: [0, 99]}]",
            "env.scenario.mix[0].num_circles",
        ),
        ("train.curriculum.mode=ladder", "train.curriculum.mode"),
    ],
)
def test_bad_entries_name_their_key(override, key):
    with pytest.raises(ConfigError) as e:
        cfg = load_config("smoke.yaml", [override])
        jaxnav.make_env(cfg.env, wrap=False)
    assert e.value.key == key and "\n" not in str(e.value)


def test_a_cap_under_one_over_the_entries_is_named():
    # 3 entries cannot each take at most 0.3
    with pytest.raises(ConfigError) as e:
        _cfg("train.curriculum={mode: success, floor: 0.05, cap: 0.3}")
    assert e.value.key == "train.curriculum.cap" and "0.333" in str(e.value)
    assert _cfg("train.curriculum={mode: success, cap: 0.4}").train.curriculum.cap == 0.4


def test_an_entry_below_its_scenarios_sizes_is_named():
    with pytest.raises(ConfigError) as e:
        jaxnav.make_env(
            load_config(
                "smoke.yaml", ["env.scenario.mix=[{name: stage1}, {name: rooms, max_segments: 8}]"]
            ).env,
            wrap=False,
        )
    assert e.value.key == "env.scenario.mix[1].max_segments"


def test_draws_follow_the_weights_and_shapes_are_the_largest(mixed):
    env, params, keys, state = mixed
    world = state.world
    entry = np.asarray(world.entry)
    freq = np.bincount(entry, minlength=3) / WORLDS
    # weights 2 : 1 : 0; the binomial std at 600 draws is 0.019
    np.testing.assert_allclose(freq, [2 / 3, 1 / 3, 0.0], atol=0.06)
    # walls: stage1's 12 (padded), pillars: random-obstacles' 2 (stage4 has none)
    assert world.segments.shape == (WORLDS, 12, 4) and world.circles.shape == (WORLDS, 2, 3)
    assert env.spec.max_pedestrians == 2


def test_an_entrys_worlds_are_the_plain_scenarios(mixed):
    """Entry e's world for a key is what env.scenario = entry e makes for that key."""
    env, params, keys, state = mixed
    world, agents = state.world, state.agents
    entry = np.asarray(world.entry)
    k_world = jax.vmap(lambda k: jax.random.split(k, 4)[0])(keys)  # what reset generates from
    for e in (0, 1):
        plain_cfg = dataclasses.replace(env.cfg, scenario=env.mixture.configs[e].scenario)
        plain_cfg = dataclasses.replace(
            plain_cfg, scenario=dataclasses.replace(plain_cfg.scenario, mix=())
        )
        plain, p_params = jaxnav.make_env(plain_cfg, wrap=False)
        sel = np.nonzero(entry == e)[0][:16]
        w, a, _ = jax.jit(jax.vmap(plain.generate, (0, None)))(k_world[sel], p_params)
        s, c = w.segments.shape[1], w.circles.shape[1]
        np.testing.assert_array_equal(np.asarray(world.segments)[sel, :s], w.segments)
        assert not np.asarray(world.segment_mask)[sel, s:].any()
        np.testing.assert_array_equal(np.asarray(world.circles)[sel, :c], w.circles)
        np.testing.assert_array_equal(np.asarray(agents.pos)[sel], a.pos)
        np.testing.assert_array_equal(np.asarray(agents.goal)[sel], a.goal)


def test_reset_gives_each_entry_its_own_pedestrians(mixed):
    env, params, keys, state = mixed
    entry, peds = np.asarray(state.world.entry), np.asarray(state.peds.mask).sum(-1)
    assert (peds[entry == 1] == 2).all() and (peds[entry != 1] == 0).all()


def test_weights_move_without_a_recompile(mixed):
    env, params, keys, _ = mixed

    @jax.jit
    def draw(weights):
        p = set_weights(params, weights)
        return jax.vmap(lambda k: env.mixture.draw(k, p))(keys[:200])

    assert (np.asarray(draw(jnp.array([0.0, 1.0, 0.0]))) == 1).all()
    assert (np.asarray(draw(jnp.array([0.0, 0.0, 5.0]))) == 2).all()
    assert draw._cache_size() == 1


def test_single_scenario_worlds_carry_no_entry():
    env, params = jaxnav.make_env(load_config("smoke.yaml").env, wrap=False)
    assert env.mixture is None and params.mix is None
