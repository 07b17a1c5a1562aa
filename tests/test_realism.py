"""Sensor and actuator realism wrappers."""

import math

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.sim import NavEnv, cast_rays
from jaxnav.sim.raycast import beam_offsets
from jaxnav.sim.types import World
from jaxnav.wrappers import innermost_state, replace_innermost
from jaxnav.wrappers.realism import SensorNoise

BASE = ["env.lidar.num_beams=16", "env.scenario.max_circles=4", "env.scenario.num_circles=[1,4]"]


def _env(*extra, wrap=True):
    cfg = jaxnav.load_config("ppo.yaml", [*BASE, *extra])
    return jaxnav.make_env(cfg.env, wrap=wrap)


# JAX compile time dominates these tests: each jits its reset and steps as one program
# (an eager reset or step costs more than its compile), and tests whose configs differ
# only in params values (not shapes or wrappers) share one compile through a fixture.
# The wrapper tests whose episodes cannot end within their few steps leave the
# autoreset out (it would compile a second reset into every step); the full stack
# below keeps it.


@pytest.fixture(scope="module")
def base_reset():
    """The bare BASE env's reset, jitted once: a sensor's calibration (range scale,
    angle offset) is a params value, so the tests varying it share this compile."""
    env, _ = _env(wrap=False)
    return env, jax.jit(env.reset)


def test_range_noise_statistics_per_range_bin():
    env, params = _env("env.sensors.range_noise=[0.01,0.02]", wrap=False)
    noise = SensorNoise(env)
    clean = jnp.linspace(0.5, 3.0, 6)[None]  # (1, 6) ranges well inside the limits
    keys = jax.random.split(jax.random.PRNGKey(0), 20000)
    draws = jax.jit(jax.vmap(lambda k: noise._noisy_scan(k, clean, params)))(keys)[:, 0] * 3.5
    mean, std = np.asarray(draws.mean(0)), np.asarray(draws.std(0))
    want = 0.01 + 0.02 * np.asarray(clean[0])
    np.testing.assert_allclose(
        mean, np.asarray(clean[0]), atol=3 * want.max() / math.sqrt(2e4) + 1e-3
    )
    np.testing.assert_allclose(std, want, rtol=0.05)


@pytest.mark.parametrize("mode", ["max", "nan", "zero"])
def test_dropout_rate_and_reporting(mode):
    env, params = _env("env.sensors.dropout=0.2", f"env.sensors.dropout_value={mode}", wrap=False)
    noise = SensorNoise(env, mode)
    clean = jnp.full((1, 1000), 1.0)
    out = np.asarray(noise._noisy_scan(jax.random.PRNGKey(1), clean, params))
    dropped = {"max": out == 1.0, "nan": np.isnan(out), "zero": out == 0.0}[mode]
    assert dropped.mean() == pytest.approx(0.2, abs=0.03)


def test_drift_and_offset_applied_exactly(base_reset):
    _, params = _env("env.sensors.range_scale=0.97", "env.sensors.angle_offset=0.05", wrap=False)
    _, reset = base_reset
    _, state = reset(jax.random.PRNGKey(2), params)
    a, w = state.agents, state.world
    circles = jnp.concatenate([w.circles, jnp.zeros((1, 3))])  # no other robots
    angles = a.theta[0] + 0.05 + beam_offsets(16, params.lidar.fov)
    clean = jax.jit(cast_rays)(
        a.pos[0],
        angles,
        w.segments,
        circles,
        100.0,  # the true distance, well past the lidar's range
        w.segment_mask,
        jnp.concatenate([w.circle_mask, jnp.array([False])]),
    )
    clean = np.asarray(clean)
    scaled = 0.97 * clean
    want = np.where(scaled < 3.5, scaled, 3.5)  # scaled truth, then the range limit
    np.testing.assert_allclose(np.asarray(state.scans[0, -1]), want, atol=1e-5)
    assert float(a.lidar_offset[0]) == pytest.approx(0.05) and float(
        a.range_scale[0]
    ) == pytest.approx(0.97)


def test_range_drift_keeps_no_return_at_max_range(base_reset):
    # one wall at 3.6 m ahead, nothing behind: with a 0.97 drift the wall reads
    # 0.97 * 3.6 = 3.492 m (inside the 3.5 m range) and empty space reads 3.5 m, not
    # 0.97 * 3.5 = 3.395 m (a phantom ring of obstacles)
    _, params = _env("env.sensors.range_scale=0.97", wrap=False)
    env, reset = base_reset
    _, state = reset(jax.random.PRNGKey(2), params)
    agents = state.agents.replace(
        pos=jnp.array([[1.0, 5.0]]), theta=jnp.zeros(1), range_scale=jnp.array([0.97])
    )
    world = World(
        segments=jnp.array([[4.6, 0.0, 4.6, 10.0]]),
        segment_mask=jnp.array([True]),
        circles=jnp.zeros((0, 3)),
        circle_mask=jnp.zeros((0,), bool),
        bounds=jnp.array([-50.0, -50.0, 50.0, 50.0]),
    )
    ranges = np.asarray(jax.jit(env.scan)(world, agents, state.peds, params))[0]
    offsets = np.asarray(beam_offsets(16, params.lidar.fov))
    assert ranges[np.argmin(np.abs(offsets))] == pytest.approx(0.97 * 3.6, abs=1e-5)
    assert ranges[np.argmin(np.abs(np.abs(offsets) - math.pi))] == 3.5


def test_actuation_latency_takes_effect_exactly_k_steps_later():
    # dt = 0.2 s, 0.4 s latency: the command issued at step t acts at step t + 2
    env, params = _env(
        "env.sensors.act_latency=0.4",
        "env.robot.max_acc_v=100",
        "env.robot.max_acc_w=100",
        "env.autoreset=false",
    )
    cmds = jnp.array([[[1.0, 0.5 * t - 1.0]] for t in range(6)], jnp.float32)  # (6, 1, 2)

    @jax.jit
    def omegas_under(cmds):
        _, state = env.reset(jax.random.PRNGKey(3), params)

        def body(state, tc):
            t, c = tc
            _, state, *_ = env.step(jax.random.PRNGKey(t), state, c, params)
            return state, innermost_state(state).agents.vel[0, 1]

        return jax.lax.scan(body, state, (jnp.arange(6), cmds))[1]

    omegas = [float(w) for w in omegas_under(cmds)]
    max_w = float(params.robot.max_w)
    assert omegas[:2] == [0.0, 0.0]
    for t in range(2, 6):
        assert omegas[t] == pytest.approx(float(cmds[t - 2][0, 1]) * max_w, abs=1e-5)


def test_actuation_latency_waits_at_standstill_under_randomized_limits():
    # reversing allowed only by domain randomization (min_v drawn at -0.2 m/s): the
    # commands queued before the first real one must still mean v = 0, not full reverse
    env, params = _env(
        "env.sensors.act_latency=0.4",
        "env.randomize={min_v: [-0.2, -0.2]}",
        "env.robot.max_acc_v=100",
        "env.autoreset=false",
    )

    @jax.jit
    def speeds():
        _, state = env.reset(jax.random.PRNGKey(3), params)
        v = []
        for t in range(2):
            _, state, *_ = env.step(jax.random.PRNGKey(t), state, jnp.ones((1, 2)), params)
            v.append(innermost_state(state).agents.vel[0, 0])
        return jnp.stack(v), state.inner.params.robot.min_v

    v, min_v = speeds()
    assert float(min_v) == pytest.approx(-0.2)  # the draw that allows reversing
    np.testing.assert_allclose(np.asarray(v), 0.0, atol=1e-6)


def test_observation_latency_returns_the_observation_k_steps_old():
    env, params = _env("env.sensors.obs_latency=0.4", "env.autoreset=false")
    bare = env.unwrapped

    @jax.jit
    def returned_and_true_obs():
        _, state = env.reset(jax.random.PRNGKey(4), params)

        def body(state, t):
            obs, state, *_ = env.step(jax.random.PRNGKey(t), state, jnp.full((1, 2), 0.5), params)
            return state, (obs, bare.observe(innermost_state(state), params)[0])

        first = bare.observe(innermost_state(state), params)[0]
        returned, true_obs = jax.lax.scan(body, state, jnp.arange(5))[1]
        return returned, jnp.concatenate([first[None], true_obs])

    returned, true_obs = returned_and_true_obs()
    for t in range(1, 6):  # the obs returned by step t is the true one of step t - 2
        want = true_obs[max(t - 2, 0)]
        np.testing.assert_allclose(np.asarray(returned[t - 1]), np.asarray(want), atol=1e-6)


def test_track_dropout_empties_slots_per_step_and_robots_per_episode():
    env, params = _env(
        "env.num_agents=4",
        "env.observation.num_neighbors=3",
        "env.sensors.track_dropout=0.3",
        "env.sensors.tracks_lost=0.5",
        "env.autoreset=false",
    )
    bare = env.unwrapped
    lo, hi = bare.layout.slices["neighbors"]

    @jax.jit
    def returned_and_true(key):
        def episode(k):
            _, state = env.reset(k, params)

            def body(state, t):
                act = jnp.zeros((4, 2))
                obs, state, *_ = env.step(jax.random.fold_in(k, t), state, act, params)
                return state, (obs, bare.observe(innermost_state(state), params)[0])

            return jax.lax.scan(body, state, jnp.arange(6))[1]

        return jax.vmap(episode)(jax.random.split(key, 64))

    got, want = (
        np.asarray(x)[..., lo:hi].reshape(64, 6, 4, 3, 6)
        for x in returned_and_true(jax.random.PRNGKey(0))
    )
    real = want[..., 5] > 0.5  # (worlds, steps, robots, slots) a true neighbour there
    kept = (got == want).all(-1)
    emptied = (got == 0).all(-1)
    assert (kept | emptied).all()  # a slot is the true one or the padding, nothing else
    lost = (emptied | ~real).all(axis=(1, 3))  # (worlds, robots) no track on any step
    assert 0.4 < lost.mean() < 0.6
    # the other robots lose each real track on 30% of their steps, independently
    rate = emptied[~lost[:, None, :, None].repeat(6, 1).repeat(3, 3) & real].mean()
    assert 0.25 < rate < 0.35
    with pytest.raises(jaxnav.ConfigError, match="tracks_lost: .*num_neighbors >= 1"):
        jaxnav.load_config("ppo.yaml", ["env.sensors.tracks_lost=0.5"])


def test_shield_stops_forward_motion_in_front_of_a_wall_and_allows_turning():
    env, params = _env("env.safety.shield=true", "env.safety.penalty=-0.5", "env.autoreset=false")
    bare = env.unwrapped

    @jax.jit
    def forward_and_turn():
        _, state = env.reset(jax.random.PRNGKey(5), params)
        sim = innermost_state(state)
        # 0.18 m from the wall (lidar range), the burger radius 0.105 m: no contact yet
        agents = sim.agents.replace(pos=jnp.array([[0.18, 2.0]]), theta=jnp.array([jnp.pi]))
        world = sim.world.replace(
            circle_mask=jnp.zeros_like(sim.world.circle_mask),
            segment_mask=jnp.arange(sim.world.segments.shape[0]) < 4,
        )
        sim = sim.replace(agents=agents, world=world)
        sim = sim.replace(scans=bare.scan(world, agents, sim.peds, params)[:, None])
        state = replace_innermost(state, sim)
        forward = env.step(jax.random.PRNGKey(0), state, jnp.array([[1.0, 0.0]]), params)
        turn = env.step(jax.random.PRNGKey(1), state, jnp.array([[-1.0, 1.0]]), params)
        return forward, turn[1]

    (_, s1, r, term, _, info), s2 = forward_and_turn()
    a1 = innermost_state(s1).agents
    assert bool(info["shield"][0]) and not bool(term[0])
    np.testing.assert_allclose(np.asarray(a1.pos), [[0.18, 2.0]], atol=1e-6)
    assert float(info["reward_terms"]["shield"][0]) == pytest.approx(-0.5)
    assert float(innermost_state(s2).agents.theta[0]) > math.pi + 0.1  # turned


def test_domain_randomization_within_ranges_and_differs_across_worlds():
    env, params = _env("env.randomize={dt: [0.15, 0.25], max_w: [1.0, 2.0]}")
    keys = jax.random.split(jax.random.PRNGKey(6), 64)
    _, states = jax.jit(jax.vmap(env.reset, (0, None)))(keys, params)
    dr = states.inner  # EpisodeStats -> DomainRandomization
    dt, mw = np.asarray(dr.params.dt), np.asarray(dr.params.robot.max_w)
    assert (dt >= 0.15).all() and (dt <= 0.25).all() and dt.std() > 0.01
    assert (mw >= 1.0).all() and (mw <= 2.0).all() and mw.std() > 0.1


def test_randomized_sensor_fields_reach_the_wrappers_that_use_them():
    # dropout drawn per world (none configured): the noise wrapper must see the draw
    env, params = _env("env.randomize={dropout: [0.5, 0.5]}", "env.sensors.dropout_value=zero")
    obs, _ = jax.jit(env.reset)(jax.random.PRNGKey(7), params)
    lo, hi = env.unwrapped.layout.slices["lidar"]
    assert np.mean(np.asarray(obs[:, lo:hi]) == 0.0) == pytest.approx(0.5, abs=0.3)


def test_bad_randomize_field_is_rejected():
    with pytest.raises(jaxnav.ConfigError, match="env.randomize.lidar_fov"):
        jaxnav.load_config("ppo.yaml", ["env.randomize={lidar_fov: [1, 2]}"])


ALL = [
    "env.sensors.range_noise=[0.01,0.02]",
    "env.sensors.dropout=0.05",
    "env.sensors.obs_latency=[0,0.2]",
    "env.sensors.act_latency=[0.08,0.2]",
    "env.safety.shield=true",
    "env.randomize={dt: [0.15, 0.25]}",
    "env.sensors.range_scale=[0.97,1.0]",
    "env.sensors.angle_offset=[-0.05,0.05]",
    "env.sensors.odom_noise=0.01",
    "env.max_steps=30",
]


def test_full_realism_stack_keeps_the_env_contract():
    env, params = _env(*ALL)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def rollout(key):
        keys = jax.random.split(key, 8)
        obs, state = jax.vmap(env.reset, (0, None))(keys, params)

        def body(c, k):
            obs, state = c
            act = jax.random.uniform(k, (8, 1, 2), minval=-1, maxval=1)
            obs, state, r, *_ = jax.vmap(env.step, (0, 0, 0, None))(
                jax.random.split(k, 8), state, act, params
            )
            return (obs, state), (obs, r)

        return jax.lax.scan(body, (obs, state), jax.random.split(key, 80))[1]

    obs1, r1 = rollout(jax.random.PRNGKey(0))
    obs2, r2 = rollout(jax.random.PRNGKey(0))
    assert np.isfinite(np.asarray(obs1)).all() and np.isfinite(np.asarray(r1)).all()
    np.testing.assert_array_equal(np.asarray(obs1), np.asarray(obs2))
    assert NavEnv  # the bare env stays importable next to the wrappers


PEDS = ["env.scenario.max_pedestrians=2", "env.scenario.num_pedestrians=2"]


@pytest.fixture(scope="module")
def ped_env():
    """The bare env with two constant-velocity pedestrians, its reset, step and lidar
    scan jitted once: the pedestrians' speed is a params value, so the tests drawing
    other speeds share these compiles."""
    env, _ = _env(*PEDS, wrap=False)
    return env, jax.jit(env.reset), jax.jit(env.step), jax.jit(env.scan)


def test_pedestrians_move_at_constant_velocity_bounce_and_are_seen(ped_env):
    _, params = _env(*PEDS, "env.scenario.pedestrian_speed=0.5", wrap=False)
    env, reset, step, scan = ped_env
    _, state = reset(jax.random.PRNGKey(7), params)
    peds = state.peds
    assert bool(peds.mask.all())
    np.testing.assert_allclose(np.linalg.norm(np.asarray(peds.vel), axis=-1), 0.5, rtol=1e-5)
    a = state.agents
    gaps = np.linalg.norm(np.asarray(peds.pos)[:, None] - np.asarray(a.pos)[None], axis=-1)
    assert (gaps > np.asarray(peds.radius)[:, None] + np.asarray(a.radius)[None]).all()
    # constant velocity between bounces
    _, s1, *_ = step(jax.random.PRNGKey(0), state, jnp.full((1, 2), -1.0), params)
    np.testing.assert_allclose(
        np.asarray(s1.peds.pos), np.asarray(peds.pos + peds.vel * params.dt), atol=1e-5
    )
    # a pedestrian about to leave the arena turns back
    wall = state.peds.replace(
        pos=jnp.array([[3.85, 2.0], [2.0, 2.0]]),
        vel=jnp.array([[0.5, 0.0], [0.0, 0.5]]),
        radius=jnp.array([0.2, 0.2]),
    )
    _, s2, *_ = step(jax.random.PRNGKey(0), state.replace(peds=wall), jnp.zeros((1, 2)), params)
    assert float(s2.peds.vel[0, 0]) == -0.5 and float(s2.peds.pos[0, 0]) <= 3.8 + 1e-6
    # and the lidar sees them: put one 1 m straight ahead of the robot
    ahead = state.agents.pos[0] + jnp.array([jnp.cos(a.theta[0]), jnp.sin(a.theta[0])])
    seen = state.peds.replace(pos=state.peds.pos.at[0].set(ahead), radius=jnp.array([0.3, 0.3]))
    world = state.world.replace(
        circle_mask=jnp.zeros_like(state.world.circle_mask),
        segment_mask=jnp.zeros_like(state.world.segment_mask),
    )
    ranges = scan(world, a, seen, params)
    front = int(np.argmin(np.abs(np.asarray(beam_offsets(16, params.lidar.fov)))))
    assert float(ranges[0, front]) == pytest.approx(0.7 * float(a.range_scale[0]), abs=1e-4)


def test_pedestrians_bounce_off_inner_walls_and_pillars(ped_env):
    _, params = _env(*PEDS, wrap=False)
    _, reset, step, _ = ped_env
    _, state = reset(jax.random.PRNGKey(7), params)
    w = state.world
    # one vertical wall at x = 2 and one pillar of radius 0.3 at (2, 3.2); nothing else
    world = w.replace(
        segments=w.segments.at[0].set(jnp.array([2.0, 0.5, 2.0, 2.5])),
        segment_mask=jnp.zeros_like(w.segment_mask).at[0].set(True),
        circles=w.circles.at[0].set(jnp.array([2.0, 3.2, 0.3])),
        circle_mask=jnp.zeros_like(w.circle_mask).at[0].set(True),
    )
    peds = state.peds.replace(
        pos=jnp.array([[1.6, 1.5], [1.2, 3.2]]),
        vel=jnp.array([[0.6, 0.3], [1.0, 0.0]]),
        radius=jnp.array([0.25, 0.2]),
    )
    state = state.replace(world=world, peds=peds)
    xs = []
    for t in range(5):  # each bounces once (by step 2) and is still heading back
        _, state, *_ = step(jax.random.PRNGKey(t), state, jnp.zeros((1, 2)), params)
        xs.append(np.asarray(state.peds.pos))
    xs = np.stack(xs)
    assert (xs[:, 0, 0] < 2.0 - 0.25 + 1e-6).all()  # never through the wall
    gap = np.linalg.norm(xs[:, 1] - np.array([2.0, 3.2]), axis=-1)
    assert (gap > 0.3 + 0.2 - 1e-6).all()  # never into the pillar
    # reflected about the contact normals: x flips, y kept (wall); head-on: straight back
    np.testing.assert_allclose(np.asarray(state.peds.vel), [[-0.6, 0.3], [-1.0, 0.0]], atol=1e-6)


def test_policy_driven_pedestrians_follow_the_policy_capped_at_their_speed():
    def towards_robot(key, state, params):  # asks for 10 m/s straight at robot 0
        d = state.agents.pos[0] - state.peds.pos
        return 10.0 * d / jnp.linalg.norm(d, axis=-1, keepdims=True)

    cfg = jaxnav.load_config(
        "ppo.yaml",
        [
            *BASE,
            "env.scenario.max_pedestrians=2",
            "env.scenario.num_pedestrians=2",
            "env.scenario.pedestrian_speed=0.4",
            "env.scenario.pedestrian_motion=policy",
            "env.scenario.num_circles=[0,0]",
            "env.scenario.num_walls=[0,0]",
        ],
    )
    env, params = jaxnav.make_env(cfg.env, wrap=False, pedestrian_policy=towards_robot)

    @jax.jit
    def reset_and_step():
        _, state = env.reset(jax.random.PRNGKey(3), params)
        return state, env.step(jax.random.PRNGKey(0), state, jnp.zeros((1, 2)), params)[1]

    state, s1 = reset_and_step()
    d = state.agents.pos[0] - state.peds.pos
    want = state.peds.pos + 0.4 * params.dt * d / jnp.linalg.norm(d, axis=-1, keepdims=True)
    np.testing.assert_allclose(np.asarray(s1.peds.pos), np.asarray(want), atol=1e-5)
    with pytest.raises(jaxnav.ConfigError, match="pedestrian_motion"):
        jaxnav.make_env(jaxnav.load_config("ppo.yaml").env, pedestrian_policy=towards_robot)
    # no policy given: ORCA pedestrians (the crowd suites' model), so training sees them
    env, _ = jaxnav.make_env(cfg.env, wrap=False)
    assert env.motion_ctx.policy is not None


def test_pedestrians_follow_waypoint_loops():
    env, params = _env(
        "env.scenario.max_pedestrians=1",
        "env.scenario.num_pedestrians=1",
        "env.scenario.pedestrian_motion=waypoints",
        "env.scenario.num_waypoints=2",
        wrap=False,
    )

    @jax.jit
    def walk():
        _, state = env.reset(jax.random.PRNGKey(8), params)
        peds = state.peds.replace(
            pos=jnp.array([[1.0, 1.0]]),
            speed=jnp.array([0.5]),
            waypoints=jnp.array([[[1.25, 1.0], [1.25, 1.25]]]),
            wp_index=jnp.zeros((1,), jnp.int32),
        )

        def body(state, t):
            _, state, *_ = env.step(jax.random.PRNGKey(t), state, jnp.full((1, 2), -1.0), params)
            return state, state.peds.pos[0]

        return jax.lax.scan(body, state.replace(peds=peds), jnp.arange(6))

    state, path = walk()
    want = [[1.1, 1.0], [1.2, 1.0], [1.25, 1.0], [1.25, 1.1], [1.25, 1.2], [1.25, 1.25]]
    # 0.1 m per step: reach (1.25, 1) after 3 steps, then turn up
    np.testing.assert_allclose(np.asarray(path), want, atol=1e-6)
    assert int(state.peds.wp_index[0]) == 0  # the loop starts over


def test_csv_replay_reproduces_the_file(tmp_path):
    f = tmp_path / "crowd.csv"
    f.write_text(
        "t,id,x,y\n0.0,a,1.0,1.0\n1.0,a,2.0,1.0\n2.0,a,2.0,2.0\n0.4,b,3.0,3.0\n0.8,b,3.0,2.6\n"
    )
    env, params = _env(
        "env.scenario.max_pedestrians=3",
        "env.scenario.pedestrian_motion=replay",
        f"env.scenario.pedestrian_file={f}",
        wrap=False,
    )

    @jax.jit
    def replay():
        _, state = env.reset(jax.random.PRNGKey(9), params)

        def body(state, t):
            _, state, *_ = env.step(jax.random.PRNGKey(t), state, jnp.full((1, 2), -1.0), params)
            return state, (state.peds.pos, state.peds.mask)

        first = (state.peds.pos[None], state.peds.mask[None])
        rest = jax.lax.scan(body, state, jnp.arange(1, 11))[1]
        return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), first, rest)

    # dt = 0.2 s: the file's timestamps fall on steps 0, 2, 4, 5, 10
    pos, mask = (np.asarray(x) for x in replay())
    seen = {t: (pos[t], mask[t]) for t in range(11)}
    np.testing.assert_allclose(seen[0][0][0], [1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(seen[5][0][0], [2.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(seen[10][0][0], [2.0, 2.0], atol=1e-6)
    np.testing.assert_allclose(seen[2][0][1], [3.0, 3.0], atol=1e-6)
    np.testing.assert_allclose(seen[4][0][1], [3.0, 2.6], atol=1e-6)
    np.testing.assert_allclose(seen[3][0][1], [3.0, 2.8], atol=1e-6)  # interpolated
    assert [bool(seen[t][1][1]) for t in (1, 2, 4, 5)] == [False, True, True, False]
    assert not seen[0][1][2]  # padding never appears


def test_bad_pedestrian_csv_names_file_and_row(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("t,id,x,y\n0.0,a,1.0,1.0\n0.5,a,oops,1.0\n")
    cfg = jaxnav.load_config(
        "ppo.yaml",
        [
            "env.scenario.max_pedestrians=2",
            "env.scenario.pedestrian_motion=replay",
            f"env.scenario.pedestrian_file={f}",
        ],
    )
    with pytest.raises(jaxnav.ConfigError, match=r"bad.csv: row 3: t, x, y must be numbers"):
        NavEnv(cfg.env)
