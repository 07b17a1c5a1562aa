"""Env contract: jit, no retracing, finite long rollouts, determinism, vmap, autoreset."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.sim.collision import KIND_WALL
from jaxnav.wrappers import innermost_state, replace_innermost


def test_reset_step_shapes(bare_jitted):
    env, params, reset, step = bare_jitted
    obs, state = reset(jax.random.PRNGKey(0), params)
    assert obs.shape == (1, env.obs_size) and obs.dtype == jnp.float32
    out = step(jax.random.PRNGKey(1), state, jnp.zeros((1, 2)), params)
    obs2, _, r, term, trunc, info = out
    assert obs2.shape == obs.shape and r.shape == term.shape == trunc.shape == (1,)
    assert set(info["reward_terms"]) >= {"goal", "collision", "progress"}
    lo, hi = env.layout.slices["lidar"]
    assert hi - lo == 8 and float(obs[0, lo:hi].min()) > 0 and float(obs[0, lo:hi].max()) <= 1


@pytest.fixture(scope="module")
def traced_step(wrapped_env):
    """The wrapped env's step, jitted once for this module and failing on a second trace:
    the tests that step the wrapped env share its one compile and all check that new
    states, actions and params values never retrace it."""
    env = wrapped_env[0]

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(key, state, action, params):
        return env.step(key, state, action, params)

    return step


def test_no_retracing(wrapped_env, traced_step):
    _, params, reset, _ = wrapped_env
    _, state = reset(jax.random.PRNGKey(0), params)
    for i in range(3):
        out = traced_step(
            jax.random.PRNGKey(i), state, jnp.full((1, 2), 0.1 * i, jnp.float32), params
        )
        state = out[1]
    # params with other values (domain randomization) reuse the trace too
    traced_step(
        jax.random.PRNGKey(9), state, jnp.zeros((1, 2)), params.replace(dt=jnp.float32(0.1))
    )


def _rollout(env, params, steps, worlds):
    """A jitted ``run(key)``: reset ``worlds`` worlds and take ``steps`` random steps."""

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

    return jax.jit(run)


@pytest.fixture(scope="module")
def long_rollouts(wrapped_env):
    """300 random steps in each of 1024 worlds, compiled once and run twice from one key.

    A second, independent trace must lower to the very same program (nothing random or
    stateful at trace time), so one compile run twice checks what two compiles would.
    """
    env, params, _, _ = wrapped_env
    key = jax.random.PRNGKey(3)
    lowered = _rollout(env, params, 300, 1024).lower(key)
    same_trace = _rollout(env, params, 300, 1024).lower(key).as_text() == lowered.as_text()
    run = lowered.compile()
    return same_trace, run(key), run(key)


def test_long_vmapped_rollout_is_finite_and_deterministic(long_rollouts):
    same_trace, ((_, s1), (obs, rew, term, trunc, info)), ((_, s2), (obs2, *_)) = long_rollouts
    assert np.isfinite(np.asarray(obs)).all() and np.isfinite(np.asarray(rew)).all()
    # 300 steps > max_steps=200: every world hit an end and autoreset at least once
    assert np.asarray(info["world_done"]).any(axis=0).all()
    assert same_trace
    np.testing.assert_array_equal(np.asarray(obs), np.asarray(obs2))


def test_vmapped_over_1024_worlds(wrapped_env, long_rollouts):
    env = wrapped_env[0]
    _, ((_, state), (obs, rew, *_)), _ = long_rollouts
    assert obs.shape == (300, 1024, 1, env.obs_size) and np.isfinite(np.asarray(rew)).all()
    # the worlds are independent draws, not one world broadcast 1024 times
    goals = np.asarray(innermost_state(state).agents.goal[:, 0])
    assert len(np.unique(goals.round(4), axis=0)) > 1000


def test_autoreset_final_obs_and_truncation(wrapped_env, traced_step):
    _, params, reset, _ = wrapped_env
    params = params.replace(max_steps=jnp.int32(3))  # a value, not a shape: same compile
    obs, state = reset(jax.random.PRNGKey(0), params)
    stop = jnp.array([[-1.0, 0.0]])  # v = min_v = 0: stand still
    for t in range(3):
        obs, state, r, term, trunc, info = traced_step(jax.random.PRNGKey(t), state, stop, params)
    assert bool(trunc[0]) and not bool(term[0]) and bool(info["world_done"])
    assert bool(info["episode"]["done"]) and int(info["episode"]["length"][0]) == 3
    assert bool(info["episode"]["timeout"][0])
    # the returned obs is the new episode's, final_obs the one the step produced
    assert not np.allclose(np.asarray(obs), np.asarray(info["final_obs"]))
    assert int(innermost_state(state).time) == 0 and int(state.length[0]) == 0


def test_collision_terminates_and_freezes(bare_jitted):
    _, params, reset, step = bare_jitted
    _, state = reset(jax.random.PRNGKey(0), params)
    # a robot facing a wall 0.3 m ahead, driving at full speed
    agents = state.agents.replace(
        pos=jnp.array([[0.4, 2.0]]), theta=jnp.array([jnp.pi]), goal=jnp.array([[3.5, 2.0]])
    )
    world = state.world.replace(
        circle_mask=jnp.zeros_like(state.world.circle_mask), segment_mask=jnp.arange(6) < 4
    )
    state = state.replace(agents=agents, world=world)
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


def test_goal_reached_with_greedy_in_empty_arena(bare_jitted):
    from jaxnav.baselines import greedy_action

    env, params, reset, step = bare_jitted
    # an empty arena and a 400-step limit are params values: the shared compile serves
    empty = jnp.zeros(2, jnp.int32)
    params = params.replace(
        max_steps=jnp.int32(400),
        scenario=params.scenario.replace(num_circles=empty, num_walls=empty),
    )
    policy = jax.jit(lambda obs: greedy_action(env, obs))
    obs, state = reset(jax.random.PRNGKey(0), params)
    assert not bool(state.world.circle_mask.any()) and int(state.world.segment_mask.sum()) == 4
    goal = 0.0
    for t in range(400):
        obs, state, _, _, _, info = step(jax.random.PRNGKey(t), state, policy(obs), params)
        goal += float(info["reward_terms"]["goal"][0])
    assert bool(state.agents.success[0])
    assert goal == 10.0  # paid once, on the step the goal is reached


def test_angular_change_and_centripetal_read_the_executed_velocity(bare_jitted):
    from jaxnav.sim.reward import TERMS

    env, params, reset, step = bare_jitted
    assert env.kind == "diff"
    k, c = TERMS.index("angular_change"), TERMS.index("centripetal")
    weights = params.reward.weights.at[k].set(-1.0).at[c].set(-2.0)
    params = params.replace(reward=params.reward.replace(weights=weights))
    _, state = reset(jax.random.PRNGKey(0), params)
    w0 = w1 = 0.0
    for t, turn in enumerate([1.0, 1.0, -1.0]):  # full left, full left, full right
        w0 = float(state.agents.vel[0, 1])
        _, state, _, term, _, info = step(
            jax.random.PRNGKey(t), state, jnp.array([[0.0, turn]]), params
        )
        if bool(term[0]):
            break
        v1, w1 = (float(x) for x in state.agents.vel[0])
        terms = info["reward_terms"]
        assert float(terms["angular_change"][0]) == pytest.approx(-abs(w1 - w0))
        assert float(terms["centripetal"][0]) == pytest.approx(-2.0 * abs(v1 * w1), abs=1e-6)
    assert w1 < w0  # the last step reversed the turn: a change was paid
    assert v1 > 0.0  # action 0 is a forward speed on this robot: the arc was paid too


def test_multi_agent_per_agent_done(multi_env):
    env, params, _, _ = multi_env

    @jax.jit  # reset and step in one program: one compile instead of two
    def reset_then_finish_agent_0(key):
        obs, state = env.reset(key, params)
        agents = innermost_state(state).agents
        # put agent 0 on its goal: it finishes alone; the others keep running
        inner = innermost_state(state).replace(
            agents=agents.replace(pos=agents.pos.at[0].set(agents.goal[0] - jnp.array([0.05, 0.0])))
        )
        out = env.step(
            jax.random.PRNGKey(2), replace_innermost(state, inner), jnp.zeros((3, 2)), params
        )
        return obs, state, out

    obs, state, (_, _, r, term, trunc, info) = reset_then_finish_agent_0(jax.random.PRNGKey(1))
    assert obs.shape == (3, env.obs_size)
    lo, hi = env.layout.slices["neighbors"]
    assert hi - lo == 12 and np.asarray(obs[:, lo + 5]).all()  # first neighbour is valid
    radius = np.asarray(innermost_state(state).agents.radius)
    assert (radius >= 0.2).all() and (radius <= 0.8).all()
    assert bool(term[0]) and bool(info["success"][0]) and float(r[0]) >= 1.0
    assert not bool(info["world_done"])
