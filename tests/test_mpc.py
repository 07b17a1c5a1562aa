"""The privileged MPC baseline: its candidate set, its predictions, what it refuses, and
a closed loop through the real env where driving straight meets a disc head-on (the
MPC, and straight driving behind the predictive dodge of jaxnav.deploy.dodge).

One jitted closed loop serves every case (the controller is picked by a traced flag),
so the env step and the planner compile once.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.baselines.greedy import greedy_action
from jaxnav.baselines.mpc import command_sequences, mpc_controller, predicted_tracks
from jaxnav.deploy.dodge import SPEEDS, TURNS, DodgeSpec
from jaxnav.eval.controller import dodged
from jaxnav.sim.collision import KIND_PEDESTRIAN
from jaxnav.sim.env import NavEnv

STEPS = 110  # 22 s at dt 0.2: the 2.4 m trip takes 11 s at the burger's 0.22 m/s, and a dodge
# may have to let the disc pass twice (it bounces back off the far wall after 6 s)


def test_command_sequences_pair_every_grid_command():
    seqs = np.asarray(command_sequences(horizon=6, switch=2))
    grid = len(SPEEDS) * len(TURNS)
    assert seqs.shape == (grid * grid, 6, 2)
    # each sequence holds one command for `switch` steps, then another
    assert np.all(seqs[:, 0] == seqs[:, 1]) and np.all(seqs[:, 2:] == seqs[:, 2:3])
    pairs = {(tuple(s[0]), tuple(s[-1])) for s in seqs}
    assert len(pairs) == grid * grid
    assert ((0.0, 0.0), (1.0, 0.0)) in pairs  # wait, then go straight


def _env_params(overrides: list[str]) -> tuple[NavEnv, object]:
    env, params = jaxnav.make_env(jaxnav.load_config(None, overrides).env)
    return env.unwrapped, params


def _env(overrides: list[str]) -> NavEnv:
    return _env_params(overrides)[0]


def test_refuses_what_it_cannot_plan():
    with pytest.raises(ValueError, match="differential-drive"):
        mpc_controller(_env(["env.dynamics=holonomic"]))
    with pytest.raises(ValueError, match="differential-drive"):
        mpc_controller(_env(["env.actions=discrete11"]))
    with pytest.raises(ValueError, match="switch"):
        mpc_controller(_env([]), horizon=5, switch=5)
    with pytest.raises(ValueError, match="predict"):
        mpc_controller(_env([]), predict="oracle")


@pytest.fixture(scope="module")
def world():
    """An empty 4 x 4 m room, one burger at (0.8, 2) heading +x for a goal at (3.2, 2),
    and one disc (r 0.25 m) at (2.6, 2) coming straight at it at 0.6 m/s: 1.8 m apart,
    closing at 0.82 m/s, far faster than the robot can back away. (env, params, state)."""
    env, params = _env_params(
        [
            "env.scenario.num_circles=[0,0]",
            "env.scenario.num_walls=[0,0]",
            "env.scenario.max_pedestrians=1",
            "env.scenario.num_pedestrians=[1,1]",
        ]
    )
    _, state = env.reset(jax.random.PRNGKey(0), params)
    agents = state.agents.replace(
        pos=jnp.array([[0.8, 2.0]]),
        theta=jnp.zeros(1),
        vel=jnp.zeros((1, 2)),
        goal=jnp.array([[3.2, 2.0]]),
    )
    peds = state.peds.replace(
        pos=jnp.array([[2.6, 2.0]]), vel=jnp.array([[-0.6, 0.0]]), radius=jnp.array([0.25])
    )
    state = state.replace(agents=agents, peds=peds)
    scans = env.scan(state.world, agents, peds, params)[:, None]
    return env, params, state.replace(scans=jnp.repeat(scans, state.scans.shape[1], axis=1))


def test_predicted_tracks_bounce_by_the_model(world):
    """The disc (r 0.25 m) reaches the wall at x = 0 after 3.9 s: the model's track turns
    back there, exactly as the world steps it; the constant-velocity one runs on."""
    env, params, state = world
    key = jax.random.PRNGKey(0)
    horizon = 30  # 6 s
    model, radius, mask = predicted_tracks(env, key, state, params, horizon, "model")
    const, *_ = predicted_tracks(env, key, state, params, horizon, "constant")
    assert model.shape == (horizon + 1, 2, 2) and radius.shape == mask.shape == (2,)
    st, stepped = state, [state.peds.pos]
    for _ in range(horizon):
        st = st.replace(peds=env.move_pedestrians(key, st, params), time=st.time + 1)
        stepped.append(st.peds.pos)
    np.testing.assert_allclose(model[:, :1], np.stack(stepped), atol=1e-5)
    x_model, x_const = np.asarray(model[:, 0, 0]), np.asarray(const[:, 0, 0])
    np.testing.assert_allclose(x_const, 2.6 - 0.6 * 0.2 * np.arange(horizon + 1), atol=1e-5)
    assert 0.25 - 1e-5 <= x_model.min() < 0.4 and x_model[-1] > x_model.min() + 0.3  # back again
    assert x_const[-1] < 0.0  # through the wall
    # the robot (standing still) is the last track, with its own radius
    np.testing.assert_allclose(model[:, 1], np.broadcast_to([0.8, 2.0], (horizon + 1, 2)))


@pytest.fixture(scope="module")
def head_on(world):
    """``run(flag) -> (success, collision kind, min gap to the disc (m))`` in
    :func:`world`: flag 0 straight to the goal, 1 the MPC (the disc's future from the
    world's model), 2 the MPC with constant-velocity predictions, 3 straight to the goal
    behind the dodge (:func:`jaxnav.eval.controller.dodged`)."""
    env, params, state = world
    obs0, _ = env.observe(state, params)
    straight = lambda key, obs, st, params: greedy_action(env, obs)
    plans = (
        mpc_controller(env, horizon=15),
        mpc_controller(env, horizon=15, predict="constant"),
        dodged(straight, env, DodgeSpec()),
    )

    def run(flag: jax.Array):
        def body(carry, key):
            obs, st = carry
            action = jax.lax.switch(
                flag,
                [
                    lambda: greedy_action(env, obs),
                    lambda: plans[0](key, obs, st, params),
                    lambda: plans[1](key, obs, st, params),
                    lambda: plans[2](key, obs, st, params),
                ],
            )
            running = ~st.agents.done[0]  # a robot at its goal is left there, passed through
            obs, st, *_ = env.step(key, st, action, params)
            gap = jnp.linalg.norm(st.agents.pos[0] - st.peds.pos[0]) - 0.25 - st.agents.radius[0]
            return (obs, st), jnp.where(running, gap, jnp.inf)

        keys = jax.random.split(jax.random.PRNGKey(1), STEPS)
        (_, st), gaps = jax.lax.scan(body, (obs0, state), keys)
        return st.agents.success[0], st.agents.collision[0], jnp.min(gaps)

    run = jax.jit(run)
    return lambda flag: tuple(np.asarray(x) for x in run(jnp.int32(flag)))


def test_straight_meets_the_disc(head_on):
    success, kind, _ = head_on(0)
    assert not success and kind == KIND_PEDESTRIAN


@pytest.mark.parametrize("flag", [1, 2, 3], ids=["model", "constant", "dodge"])
def test_mpc_steps_aside_and_arrives(head_on, flag):
    success, kind, gap = head_on(flag)
    assert success and kind == 0
    assert gap > 0.0  # it never touched the disc, on the way or after its bounce


def test_dodge_leaves_a_world_without_discs_alone():
    env, params = _env_params([])  # random obstacles, no pedestrians
    obs, state = env.reset(jax.random.PRNGKey(3), params)
    straight = lambda key, obs, st, params: greedy_action(env, obs)
    key = jax.random.PRNGKey(0)
    np.testing.assert_array_equal(
        dodged(straight, env, DodgeSpec())(key, obs, state, params),
        straight(key, obs, state, params),
    )
