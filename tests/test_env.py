"""Env contract: jit, no retracing, finite long rollouts, determinism, vmap, autoreset."""

import chex
import jax
import jax.numpy as jnp
import numpy as np

import jaxnav
from jaxnav.sim import NavEnv
from jaxnav.sim.collision import KIND_WALL
from jaxnav.wrappers import innermost_state, replace_innermost


def test_reset_step_shapes(bare_env):
    env, params = bare_env
    obs, state = jax.jit(env.reset)(jax.random.PRNGKey(0), params)
    assert obs.shape == (1, env.obs_size) and obs.dtype == jnp.float32
    out = jax.jit(env.step)(jax.random.PRNGKey(1), state, jnp.zeros((1, 2)), params)
    obs2, _, r, term, trunc, info = out
    assert obs2.shape == obs.shape and r.shape == term.shape == trunc.shape == (1,)
    assert set(info["reward_terms"]) >= {"goal", "collision", "progress"}
    lo, hi = env.layout.slices["lidar"]
    assert hi - lo == 8 and float(obs[0, lo:hi].min()) > 0 and float(obs[0, lo:hi].max()) <= 1


def test_no_retracing(small_cfg):
    env, params = jaxnav.make_env(small_cfg.env)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(key, state, action, params):
        return env.step(key, state, action, params)

    _, state = jax.jit(env.reset)(jax.random.PRNGKey(0), params)
    for i in range(3):
        out = step(jax.random.PRNGKey(i), state, jnp.full((1, 2), 0.1 * i, jnp.float32), params)
        state = out[1]
    # params with other values (domain randomization) reuse the trace too
    step(jax.random.PRNGKey(9), state, jnp.zeros((1, 2)), params.replace(dt=jnp.float32(0.1)))


def _rollout(env, params, key, steps, worlds):
    def run(key):
        keys = jax.random.split(key, worlds)
        obs, state = jax.vmap(env.reset, (0, None))(keys, params)

        def body(carry, k):
            obs, state = carry
            ka, ks = jax.random.split(k)
            act = jax.random.uniform(ka, (worlds, env.num_agents, 2), minval=-1, maxval=1)
            out = jax.vmap(env.step, (0, 0, 0, None))(
                jax.random.split(ks, worlds), state, act, params
            )
            return (out[0], out[1]), (out[0], out[2], out[3], out[4], out[5])

        return jax.lax.scan(body, (obs, state), jax.random.split(key, steps))

    return jax.jit(run)(key)


def test_long_vmapped_rollout_is_finite_and_deterministic(wrapped_env):
    env, params, _, _ = wrapped_env
    (_, s1), (obs, rew, term, trunc, info) = _rollout(env, params, jax.random.PRNGKey(3), 300, 16)
    assert np.isfinite(np.asarray(obs)).all() and np.isfinite(np.asarray(rew)).all()
    # 300 steps > max_steps=200: every world hit an end and autoreset at least once
    assert np.asarray(info["world_done"]).any(axis=0).all()
    (_, s2), (obs2, *_) = _rollout(env, params, jax.random.PRNGKey(3), 300, 16)
    np.testing.assert_array_equal(np.asarray(obs), np.asarray(obs2))


def test_vmapped_over_1024_worlds(wrapped_env):
    env, params, _, _ = wrapped_env
    _, (obs, rew, *_) = _rollout(env, params, jax.random.PRNGKey(0), 2, 1024)
    assert obs.shape == (2, 1024, 1, env.obs_size) and np.isfinite(np.asarray(rew)).all()


def test_autoreset_final_obs_and_truncation(small_cfg):
    cfg = jaxnav.load_config("ppo.yaml", ["env.max_steps=3", "env.lidar.num_beams=8"])
    env, params = jaxnav.make_env(cfg.env)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    step = jax.jit(env.step)
    stop = jnp.array([[-1.0, 0.0]])  # v = min_v = 0: stand still
    for t in range(3):
        obs, state, r, term, trunc, info = step(jax.random.PRNGKey(t), state, stop, params)
    assert bool(trunc[0]) and not bool(term[0]) and bool(info["world_done"])
    assert bool(info["episode"]["done"]) and int(info["episode"]["length"][0]) == 3
    assert bool(info["episode"]["timeout"][0])
    # the returned obs is the new episode's, final_obs the one the step produced
    assert not np.allclose(np.asarray(obs), np.asarray(info["final_obs"]))
    assert int(innermost_state(state).time) == 0 and int(state.length[0]) == 0


def test_collision_terminates_and_freezes(small_cfg):
    env = NavEnv(small_cfg.env)
    params = env.default_params()
    _, state = env.reset(jax.random.PRNGKey(0), params)
    # a robot facing a wall 0.3 m ahead, driving at full speed
    agents = state.agents.replace(
        pos=jnp.array([[0.4, 2.0]]), theta=jnp.array([jnp.pi]), goal=jnp.array([[3.5, 2.0]])
    )
    world = state.world.replace(
        circle_mask=jnp.zeros_like(state.world.circle_mask), segment_mask=jnp.arange(6) < 4
    )
    state = state.replace(agents=agents, world=world)
    step = jax.jit(env.step)
    for t in range(10):
        _, state, r, term, trunc, info = step(
            jax.random.PRNGKey(t), state, jnp.ones((1, 2)) * jnp.array([1.0, 0.0]), params
        )
        if bool(term[0]):
            break
    assert int(info["collision_kind"][0]) == KIND_WALL and float(r[0]) < -4
    frozen = state
    _, state, r, term, _, info = step(jax.random.PRNGKey(99), frozen, jnp.ones((1, 2)), params)
    assert bool(term[0]) and not bool(info["active"][0]) and float(r[0]) == 0.0
    np.testing.assert_array_equal(np.asarray(state.agents.pos), np.asarray(frozen.agents.pos))


def test_goal_reached_with_greedy_in_empty_arena():
    cfg = jaxnav.load_config(
        "ppo.yaml",
        [
            "env.scenario.num_circles=[0,0]",
            "env.scenario.num_walls=[0,0]",
            "env.lidar.num_beams=8",
            "env.max_steps=400",
        ],
    )
    from jaxnav.baselines import greedy_action
    from jaxnav.render import rollout

    env, params = jaxnav.make_env(cfg.env, wrap=False)
    states, infos = rollout(
        env, params, lambda k, o: greedy_action(env, o), jax.random.PRNGKey(0), 400
    )
    assert bool(states.agents.success[-1, 0])
    assert float(jnp.sum(infos["reward_terms"]["goal"])) == 10.0


def test_multi_agent_per_agent_done(multi_env):
    env, params, reset, step = multi_env
    obs, state = reset(jax.random.PRNGKey(1), params)
    assert obs.shape == (3, env.obs_size)
    lo, hi = env.layout.slices["neighbors"]
    assert hi - lo == 12 and np.asarray(obs[:, lo + 5]).all()  # first neighbour is valid
    radius = np.asarray(innermost_state(state).agents.radius)
    assert (radius >= 0.2).all() and (radius <= 0.8).all()
    agents = innermost_state(state).agents
    # put agent 0 on its goal: it finishes alone; the others keep running
    inner = innermost_state(state).replace(
        agents=agents.replace(pos=agents.pos.at[0].set(agents.goal[0] - jnp.array([0.05, 0.0])))
    )
    state = replace_innermost(state, inner)
    _, state, r, term, trunc, info = step(jax.random.PRNGKey(2), state, jnp.zeros((3, 2)), params)
    assert bool(term[0]) and bool(info["success"][0]) and float(r[0]) >= 1.0
    assert not bool(info["world_done"])
