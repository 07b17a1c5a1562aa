"""Variable agent counts (``env.agents_range``): absent slots are done from the start and
invisible everywhere (lidar, collisions, neighbours, statistics, losses)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.algorithms.base import step_stats
from jaxnav.config import ConfigError
from jaxnav.eval.rollout import summary
from jaxnav.eval.suites import SUITES, suite_env
from jaxnav.sim.collision import KIND_AGENT, KIND_NONE
from jaxnav.wrappers import innermost_state

N = 4
CROSSINGS = [
    "env.num_agents=4",
    "env.agents_range=[1,4]",
    "env.dynamics=cadrl",
    "env.lidar.num_beams=8",
    "env.lidar.max_range=4.0",
    "env.observation.num_neighbors=2",
    "env.scenario.name=crossings",
    "env.scenario.arena=[8,8]",
    "env.scenario.max_circles=0",
    "env.scenario.num_circles=[0,0]",
    "env.scenario.max_segments=4",
    "env.scenario.num_walls=[0,0]",
]


@pytest.fixture(scope="module")
def crossing():
    """The bare crossings env with 1-4 of 4 robots present, and its jitted functions."""
    cfg = jaxnav.load_config(None, CROSSINGS)
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    return env, params, jax.jit(env.reset), jax.jit(env.step), jax.jit(env.scan)


def _two_robots(env, params, reset, present1: bool):
    """A state with robot 0 at (2, 4) heading +x, robot 1 at (3, 4) (on robot 0's beam
    straight ahead, or overlapping it), robot 1 present or not; robots 2, 3 absent far
    off."""
    _, state = reset(jax.random.PRNGKey(0), params)
    a = state.agents
    present = jnp.array([True, present1, False, False])
    agents = a.replace(
        pos=jnp.array([[2.0, 4.0], [3.0, 4.0], [6.0, 1.0], [6.0, 7.0]]),
        theta=jnp.zeros(N),
        radius=jnp.full((N,), 0.3),
        goal=jnp.array([[2.0, 7.0], [3.0, 1.0], [6.0, 2.0], [6.0, 6.0]]),
        present=present,
        done=~present,
        success=jnp.zeros(N, bool),
        collision=jnp.zeros(N, jnp.int32),
        lidar_offset=jnp.zeros(N),
        range_scale=jnp.ones(N),
    )
    return state.replace(agents=agents)


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["env.num_agents=4", "env.agents_range=[0,3]"], "env.agents_range"),
        (["env.num_agents=4", "env.agents_range=[2,5]"], "env.agents_range"),
        (["env.num_agents=4", "env.agents_range=[3,2]"], "env.agents_range"),
        (
            ["env.num_agents=4", "env.scenario.mix=[{name: crossings, agents_range: [0, 2]}]"],
            "env.scenario.mix[0].agents_range",
        ),
        (
            [
                "env.num_agents=4",
                "env.scenario.mix=[{name: crossings}, {name: crossings, agents_range: [1, 5]}]",
            ],
            "env.scenario.mix[1].agents_range",
        ),
        (["network.neighbors=attention"], "network.neighbors"),
        (["network.neighbors=gnn", "env.observation.num_neighbors=2"], "network.neighbors"),
        (["network.neighbor_pool=median"], "network.neighbor_pool"),
    ],
)
def test_bad_config_names_the_field(overrides, key):
    with pytest.raises(ConfigError) as e:
        jaxnav.load_config(None, overrides)
    assert e.value.key == key and "\n" not in str(e.value)


def test_absent_robot_is_not_seen_by_lidar(crossing):
    env, params, reset, _, scan = crossing
    ahead = env.num_beams // 2  # the beam at index B/2 looks straight ahead
    for present1, want in ((True, 1.0 - 0.3), (False, 4.0)):
        s = _two_robots(env, params, reset, present1)
        ranges = scan(s.world, s.agents, s.peds, params)
        # robot 0 sees robot 1's surface 0.7 m ahead, or nothing within 4 m
        np.testing.assert_allclose(float(ranges[0, ahead]), want, atol=1e-5)


def test_absent_robot_overlapping_causes_no_collision(crossing):
    env, params, reset, step, _ = crossing
    for present1, kind in ((True, KIND_AGENT), (False, KIND_NONE)):
        s = _two_robots(env, params, reset, present1)
        s = s.replace(agents=s.agents.replace(pos=s.agents.pos.at[1].set(jnp.array([2.2, 4.0]))))
        _, s2, _, term, _, info = step(jax.random.PRNGKey(1), s, jnp.zeros((N, 2)), params)
        assert int(info["collision_kind"][0]) == kind
        assert not bool(info["active"][2]) and bool(term[2])  # absent: done, never active
        # an absent robot never moves, collides or succeeds
        np.testing.assert_array_equal(s2.agents.pos[2:], s.agents.pos[2:])
        assert not bool(jnp.any(info["collision"][2:] | info["success"][2:]))
    # absent slots stay inactive over steps whatever action they are given
    s = _two_robots(env, params, reset, False)
    for i in range(3):
        _, s, _, _, _, info = step(jax.random.PRNGKey(i), s, jnp.ones((N, 2)), params)
        np.testing.assert_array_equal(info["active"][1:], False)


def test_neighbour_slots_exclude_absent_robots(crossing):
    env, params, reset, _, _ = crossing
    lo, hi = env.layout.slices["neighbors"]
    observe = jax.jit(env.observe)
    for present1 in (True, False):
        s = _two_robots(env, params, reset, present1)
        obs, gap = observe(s, params)
        slots = np.asarray(obs[0, lo:hi]).reshape(2, 6)
        if present1:  # 1 m ahead in the robot frame, radius 0.3, valid; slot 2 padding
            np.testing.assert_allclose(slots[0], [1.0, 0.0, 0.0, 0.0, 0.3, 1.0], atol=1e-6)
            np.testing.assert_allclose(float(gap[0]), 0.4, atol=1e-6)
        else:  # no other robot present at all: every slot is padding, no gap
            assert np.isinf(float(gap[0]))
            np.testing.assert_array_equal(slots[0], 0.0)
        np.testing.assert_array_equal(slots[1], 0.0)


def test_counts_are_drawn_uniformly_and_fill_the_first_slots(crossing):
    env, params, _, _, _ = crossing
    keys = jax.random.split(jax.random.PRNGKey(3), 2000)
    agents = jax.jit(jax.vmap(lambda k: env.generate(k, params)[1]))(keys)
    present = np.asarray(agents.present)
    count = present.sum(1)
    # the first `count` slots, the rest absent and done from the start
    np.testing.assert_array_equal(present, np.arange(N)[None] < count[:, None])
    np.testing.assert_array_equal(np.asarray(agents.done), ~present)
    freq = np.bincount(count, minlength=N + 1)
    assert freq[0] == 0
    # uniform over 1..4: 500 each, binomial std 19.4; 4 sigma
    assert np.all(np.abs(freq[1:] - 500) < 78), freq


def test_a_mixture_entry_draws_its_own_robot_count():
    # robots crossing (env.agents_range 3-4), or one robot among pedestrians (its own 1-1)
    mix = (
        "env.scenario.mix=[{name: crossings},"
        "{name: random-obstacles, agents_range: [1, 1], max_pedestrians: 2,"
        " num_pedestrians: [2, 2]}]"
    )
    cfg = jaxnav.load_config(None, [*CROSSINGS, "env.agents_range=[3,4]", mix])
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    keys = jax.random.split(jax.random.PRNGKey(5), 400)
    world, agents, _ = jax.jit(jax.vmap(lambda k: env.generate(k, params)))(keys)
    entry, count = np.asarray(world.entry), np.asarray(agents.present).sum(1)
    crowd = entry == 1
    assert 150 < crowd.sum() < 250  # equal weights
    np.testing.assert_array_equal(count[crowd], 1)
    # the crossings entry keeps the env's 3-4, both counts drawn
    assert set(np.unique(count[~crowd])) == {3, 4}


def test_circle_swap_rings_the_robots_present():
    cfg = jaxnav.load_config(
        None,
        [
            "env.num_agents=6",
            "env.agents_range=[3,3]",
            "env.dynamics=cadrl",
            "env.lidar.num_beams=4",
            "env.scenario.name=circle-swap",
            "env.scenario.arena=[10,10]",
            "env.scenario.swap_radius=4",
        ],
    )
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    _, agents, _ = jax.jit(env.generate)(jax.random.PRNGKey(0), params)
    p = np.asarray(agents.pos[:3]) - 5.0
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 4.0, atol=1e-5)
    ang = np.sort(np.mod(np.arctan2(p[:, 1], p[:, 0]), 2 * np.pi))
    # 3 robots 120 degrees apart on the ring (not 3 of a ring of 6)
    np.testing.assert_allclose(np.diff(ang), 2 * np.pi / 3, atol=1e-4)
    np.testing.assert_allclose(np.asarray(agents.goal[:3]) - 5.0, -p, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(agents.present), [1, 1, 1, 0, 0, 0])


def test_episode_statistics_count_present_robots_only():
    ep = {
        "done": jnp.array([True, True]),  # two worlds finished this step
        "return": jnp.ones((2, 3)),
        "success": jnp.array([[True, False, False], [True, True, False]]),
        "collision": jnp.array([[False, True, False], [False, False, False]]),
        "timeout": jnp.zeros((2, 3), bool),
        "length": jnp.full((2, 3), 5),
        "present": jnp.array([[True, True, False], [True, True, True]]),
    }
    info = {"episode": ep, "active": jnp.zeros((2, 3), bool), "reward_terms": {}}
    s = step_stats(info, jnp.zeros((2, 3)))
    assert float(s["episodes"]) == 5 and float(s["success_sum"]) == 3
    assert float(s["collision_sum"]) == 1 and float(s["length_sum"]) == 25
    record = {
        "success": ep["success"],
        "collision_kind": jnp.array([[0, 3, 0], [0, 0, 0]]),
        "present": ep["present"],
        "return": jnp.zeros((2, 3)),
        "steps": jnp.ones((2, 3)),
    }
    rates = summary(record, 0.2)
    np.testing.assert_allclose(float(rates["success"]), 3 / 5)
    np.testing.assert_allclose(float(rates["collision"]), 1 / 5)
    np.testing.assert_allclose(float(rates["timeout"]), 1 / 5)


def test_wrapped_episode_reports_presence_and_suites_fill_every_slot(crossing):
    cfg = jaxnav.load_config(None, [*CROSSINGS, "env.autoreset=false"])
    env, params = jaxnav.make_env(cfg.env)  # the episode statistics wrapper
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(5), params)
    out = jax.jit(env.step)(jax.random.PRNGKey(6), state, jnp.zeros((N, 2)), params)
    info = out[-1]
    present = np.asarray(innermost_state(state).agents.present)
    np.testing.assert_array_equal(np.asarray(info["episode"]["present"]), present)
    np.testing.assert_array_equal(np.asarray(info["active"])[~present], False)
    # an evaluation suite fixes the count: all its robots present
    assert suite_env(SUITES["crossing-2"], cfg.env).agents_range is None


def test_a_checkpoint_from_before_agents_range_restores(tmp_path):
    """Snapshots without ``agents/present`` take it from the template (all present)."""
    from jaxnav.checkpoint import CheckpointDir

    template = {
        "env_state": {"agents": {"pos": jnp.zeros((2, 2)), "present": jnp.ones((2,), bool)}},
        "update": jnp.int32(0),
    }
    old = {"env_state": {"agents": {"pos": jnp.ones((2, 2))}}, "update": jnp.int32(7)}
    ck = CheckpointDir(tmp_path, keep=1)
    ck.save(8, old, {})
    restored, _ = ck.restore(8, template)
    np.testing.assert_array_equal(restored["env_state"]["agents"]["pos"], 1.0)
    np.testing.assert_array_equal(restored["env_state"]["agents"]["present"], True)
    assert int(restored["update"]) == 7
