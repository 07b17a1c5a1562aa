"""The DWA baseline: hand-made scans (one planning step) and closed loops through the
real env (a wall ahead; random-obstacle worlds against the greedy baseline).

Every jitted function is built once per module and reused with different values. Run
this file as a script for the DWA-vs-greedy numbers on more worlds:
``python tests/test_dwa.py [num_worlds]``.
"""

from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.baselines import dwa_controller, greedy_action
from jaxnav.sim.env import NavEnv
from jaxnav.sim.types import EnvParams, EnvState

BATCH = 64  # hand-made states per planning call, and worlds per closed loop
POS = np.array([2.0, 2.0], np.float32)  # hand-made robot pose: arena centre, heading +x
BEAMS = 24  # the default lidar: 24 beams over 360 degrees, 3.5 m
ANGLES = -np.pi + 2 * np.pi * np.arange(BEAMS) / BEAMS  # see jaxnav.sim.raycast.beam_offsets
MAX_RANGE = 3.5
RADIUS, MAX_V = 0.105, 0.22  # TurtleBot3 burger
HORIZON, MARGIN = 1.2, 0.08  # dwa_controller's defaults


def _default_env() -> tuple[NavEnv, EnvParams]:
    """The default single-robot world: random obstacles in 4 x 4 m, TurtleBot3 burger,
    24 beams, continuous actions."""
    cfg = jaxnav.load_config(None, [])
    env, params = jaxnav.make_env(cfg.env)
    return env.unwrapped, params


def _batched_reset(env: NavEnv):
    """(keys (W,), params) -> stacked (obs, states) as numpy: the jitted single-world
    reset per key (compiling the vmapped reset, with its rejection-sampling loops, takes
    longer than running this one W times)."""
    reset = jax.jit(env.reset)

    def batched(keys: jax.Array, params: EnvParams) -> tuple[np.ndarray, EnvState]:
        out = [reset(k, params) for k in keys]
        return jax.tree_util.tree_map(lambda *x: np.stack(x), *out)

    return batched


def _hand_states(
    states: EnvState, ranges: jax.Array, vel: jax.Array, goal_rel: jax.Array
) -> EnvState:
    """Batched states (W,) with the robot at POS heading +x.

    ranges (W, B) its latest scan (m), vel (W, 2) current (v, omega), goal_rel (W, 2)
    the goal's offset from the robot (m, world frame = robot frame here).
    """
    n = ranges.shape[0]
    agents = states.agents.replace(
        pos=jnp.broadcast_to(POS, (n, 1, 2)),
        theta=jnp.zeros((n, 1)),
        vel=vel[:, None],
        goal=(POS + goal_rel)[:, None],
    )
    return states.replace(agents=agents, scans=ranges[:, None, None, :])


def _hand_planner(env: NavEnv):
    """A jitted ``(template, ranges, vel, goal_rel, params) -> actions``: DWA vmapped
    over the hand-made states of :func:`_hand_states` (built inside the program, so a
    test's numpy inputs cost no eager dispatch)."""
    act = jax.vmap(dwa_controller(env), in_axes=(0, 0, 0, None))

    @jax.jit
    def plan(template, ranges, vel, goal_rel, params):
        obs, states = template
        keys = jax.random.split(jax.random.PRNGKey(0), ranges.shape[0])
        return act(keys, obs, _hand_states(states, ranges, vel, goal_rel), params)

    return plan


@pytest.fixture(scope="module")
def setup():
    """(env, params, reset, plan, template): reset (W,) keys -> (obs, states); plan
    from :func:`_hand_planner` (one compile for every planning test); template:
    (obs, states) of one reset, repeated BATCH times."""
    env, params = _default_env()
    reset = _batched_reset(env)
    one = reset(jax.random.PRNGKey(0)[None], params)
    template = jax.tree_util.tree_map(lambda x: np.repeat(x, BATCH, axis=0), one)
    return env, params, reset, _hand_planner(env), template


def _wall_ranges(distance: np.ndarray) -> np.ndarray:
    """(W, B) ranges (m) of infinite walls ``distance`` (W,) m ahead, perpendicular to
    the heading; MAX_RANGE where out of range."""
    c = np.cos(ANGLES)[None]
    with np.errstate(divide="ignore"):
        r = np.where(c > 1e-6, np.asarray(distance)[:, None] / np.maximum(c, 1e-6), np.inf)
    return np.minimum(r, MAX_RANGE).astype(np.float32)


def _open(n: int = BATCH) -> np.ndarray:
    """(n, B) a scan that saw nothing."""
    return np.full((n, BEAMS), MAX_RANGE, np.float32)


def _plan(setup, ranges, vel, goal_rel, params=None) -> tuple[np.ndarray, np.ndarray]:
    """DWA's (v, omega) (BATCH,) each (m/s, rad/s) for hand-made states (see
    :func:`_hand_states`), decoded from its continuous actions."""
    _, default, _, plan, template = setup
    params = default if params is None else params
    f32 = lambda x: np.asarray(x, np.float32)
    a = np.asarray(plan(template, f32(ranges), f32(vel), f32(goal_rel), params))[:, 0]
    min_v = float(params.robot.min_v)
    v = min_v + 0.5 * (a[:, 0] + 1.0) * (MAX_V - min_v)
    return v, a[:, 1] * float(params.robot.max_w)


def _arcs(v: np.ndarray, w: np.ndarray, horizon: float, k: int = 50) -> np.ndarray:
    """(W, k, 2) points along constant (v, omega) arcs from the origin heading +x."""
    t = horizon * np.arange(1, k + 1) / k
    th = w[:, None] * t
    small = np.abs(w[:, None]) < 1e-6
    ws = np.where(small, 1.0, w[:, None])
    x = np.where(small, v[:, None] * t, v[:, None] * np.sin(th) / ws)
    y = np.where(small, 0.0, v[:, None] * (1.0 - np.cos(th)) / ws)
    return np.stack([x, y], axis=-1)


def test_open_space_goal_ahead_full_speed(setup):
    _, params, *_ = setup
    v0 = np.linspace(0.0, MAX_V, BATCH)
    vel = np.stack([v0, np.zeros(BATCH)], -1)
    ahead = np.broadcast_to([1.5, 0.0], (BATCH, 2))
    v, w = _plan(setup, _open(), vel, ahead)
    # the burger reaches its 0.22 m/s within one step (2.5 m/s^2 * 0.2 s)
    np.testing.assert_allclose(v, MAX_V, atol=1e-5)
    np.testing.assert_allclose(w, 0.0, atol=1e-5)
    # with a tighter acceleration limit: the top of the window, v0 + 0.05 m/s
    slow = params.replace(robot=params.robot.replace(max_acc_v=jnp.float32(0.25)))
    v, w = _plan(setup, _open(), vel, ahead, slow)
    np.testing.assert_allclose(v, np.minimum(v0 + 0.05, MAX_V), atol=1e-5)
    np.testing.assert_allclose(w, 0.0, atol=1e-5)


def test_goal_behind_turns_towards_it(setup):
    _, params, *_ = setup
    side = np.repeat([1.0, -1.0], BATCH // 2)  # behind-left, behind-right
    bearing = side * np.deg2rad(150.0)
    goal = 1.5 * np.stack([np.cos(bearing), np.sin(bearing)], -1)
    v, w = _plan(setup, _open(), np.zeros((BATCH, 2)), goal)
    window_w = float(params.robot.max_acc_w * params.dt)  # 0.64 rad/s from rest
    assert np.all(w * side >= 0.5 * window_w), w


def test_wall_ahead_keeps_clear(setup):
    """A wall 0.5 m ahead (and closer), goal straight behind it, robot at full speed:
    the chosen arc, held for the whole horizon, stays clear of the wall by the margin;
    close to the wall DWA no longer drives straight at it."""
    dist = np.linspace(0.5, 0.22, BATCH)
    vel = np.broadcast_to([MAX_V, 0.0], (BATCH, 2))
    goal = np.stack([dist + 1.0, np.zeros(BATCH)], -1)
    v, w = _plan(setup, _wall_ranges(dist), vel, goal)
    # the wall face minus the furthest reach of the disc along the held arc
    clearance = dist[:, None] - _arcs(v, w, HORIZON)[..., 0] - RADIUS
    # 24 beams sample the wall sparsely: allow 1 cm below the margin
    assert clearance.min() >= MARGIN - 0.01, clearance.min(axis=1)
    # straight on at full speed needs 0.264 + 0.105 + 0.08 m: closer, it brakes or turns
    near = dist < MAX_V * HORIZON + RADIUS + MARGIN
    assert near.sum() > BATCH // 2
    assert np.all((v[near] < MAX_V - 1e-4) | (np.abs(w[near]) > 1e-3))


def test_command_within_dynamic_window(setup):
    _, params, *_ = setup
    rng = np.random.default_rng(0)
    max_w = float(params.robot.max_w)
    vel = np.stack([rng.uniform(-0.1, MAX_V, BATCH), rng.uniform(-max_w, max_w, BATCH)], -1)
    # clutter: random ranges, a quarter of the beams without return
    ranges = rng.uniform(0.15, MAX_RANGE, (BATCH, BEAMS))
    ranges = np.where(rng.uniform(size=(BATCH, BEAMS)) < 0.25, MAX_RANGE, ranges)
    goal = rng.uniform(-1.8, 1.8, (BATCH, 2))
    # the burger's own limits, and a slow robot that can reverse (a narrow window)
    slow = params.replace(
        robot=params.robot.replace(
            min_v=jnp.float32(-0.1), max_acc_v=jnp.float32(0.3), max_acc_w=jnp.float32(1.0)
        )
    )
    for p in (params, slow):
        min_v = float(p.robot.min_v)
        v0, w0 = np.maximum(vel[:, 0], min_v), vel[:, 1]
        v, w = _plan(setup, ranges, np.stack([v0, w0], -1), goal, p)
        # the env's limit_acceleration leaves such a command unchanged within one step
        dv, dw = float(p.robot.max_acc_v * p.dt), float(p.robot.max_acc_w * p.dt)
        eps = 1e-5
        assert np.all(v >= np.maximum(min_v, v0 - dv) - eps)
        assert np.all(v <= np.minimum(MAX_V, v0 + dv) + eps)
        assert np.all(w >= np.maximum(-max_w, w0 - dw) - eps)
        assert np.all(w <= np.minimum(max_w, w0 + dw) + eps)


def test_discrete_actions_pick_table_rows(setup):
    *_, template = setup
    cfg = jaxnav.load_config(None, ["env.actions=discrete11"])
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    plan = _hand_planner(env)
    # the continuous env's states have the same shapes: reuse its reset
    template = jax.tree_util.tree_map(lambda x: x[:3], template)
    ranges = np.concatenate([_open(2), _wall_ranges(np.array([0.2]))])
    vel = np.array([[0.0, 0.0], [0.0, 0.0], [MAX_V, 0.0]], np.float32)
    b = np.deg2rad(150.0)
    goal = np.array([[1.5, 0.0], [1.5 * np.cos(b), 1.5 * np.sin(b)], [1.5, 0.0]], np.float32)
    action = np.asarray(plan(template, ranges, vel, goal, params))[:, 0]
    assert action.dtype == np.int32 and action.shape == (3,)
    # discrete11: stop, then (full, half speed) x turn (-1, -0.5, 0, 0.5, 1) of max_w
    table = np.asarray(env.table)[action]
    np.testing.assert_array_equal(table[0], [1.0, 0.0])  # open, goal ahead: full ahead
    assert table[1, 1] > 0  # goal behind-left: a left turn
    assert table[2, 1] != 0 or table[2, 0] == 0  # a wall 0.2 m ahead: not straight on


def test_holonomic_is_rejected():
    cfg = jaxnav.load_config(None, ["env.dynamics=holonomic"])
    env, _ = jaxnav.make_env(cfg.env, wrap=False)
    with pytest.raises(ValueError, match="differential-drive"):
        dwa_controller(env)


# -- closed loops through the env -------------------------------------------------------


def _closed_loop(env: NavEnv, params: EnvParams):
    """A jitted ``(states, use_dwa) -> (success, collided, pos)`` over a batch of
    worlds: DWA (``use_dwa`` True) or greedy drives each world for ``params.max_steps``
    steps (a finished robot stays frozen). The first scan and observation are taken
    from the given states, so hand-edited worlds need no separate program; one program
    serves both policies, so the env step compiles once. success, collided (W,) bool;
    pos (W, T, 2) m."""
    steps = int(params.max_steps)
    dwa = dwa_controller(env)

    def policy(use_dwa, key, obs, state):
        return jax.lax.cond(
            use_dwa,
            lambda: dwa(key, obs, state, params),
            lambda: greedy_action(env, obs),
        )

    def one(state: EnvState, use_dwa: jax.Array):
        a = state.agents
        scans = env.scan(state.world, a, state.peds, params)[:, None]
        state = state.replace(scans=jnp.repeat(scans, state.scans.shape[1], axis=1))
        obs, _ = env.observe(state, params)

        def body(carry, key):
            obs, state = carry
            action = policy(use_dwa, key, obs, state)
            obs, state, *_ = env.step(key, state, action, params)
            return (obs, state), state.agents.pos[0]

        keys = jax.random.split(jax.random.PRNGKey(0), steps)
        (_, state), pos = jax.lax.scan(body, (obs, state), keys)
        return state.agents.success[0], state.agents.collision[0] != 0, pos

    return jax.jit(jax.vmap(one, in_axes=(0, None)))


@pytest.fixture(scope="module")
def loop(setup):
    """The closed loop of :func:`_closed_loop` on the default world's params."""
    env, params, *_ = setup
    return _closed_loop(env, params)


def _wall_worlds(states: EnvState) -> tuple[EnvState, np.ndarray]:
    """Reset states (BATCH,) turned into a wall ahead: a 1.2 m wall 0.5 m ahead of the
    robot, across its heading (headings and lateral offsets varied), the goal 1 m
    behind the wall, no pillars. Returns the states (scans not updated) and the walls
    (BATCH, 4) ``x0, y0, x1, y1`` m."""
    u = np.linspace(-1.0, 1.0, BATCH)
    start = np.stack([np.full(BATCH, 1.2), 2.0 + 0.3 * u], -1)
    theta = 0.3 * np.sin(7.0 * u)  # headings within +-0.3 rad of the wall's normal
    wall_y = 2.0 + 0.4 * np.cos(5.0 * u)  # the wall's centre, offset from the start
    walls = np.stack([np.full(BATCH, 1.7), wall_y - 0.6, np.full(BATCH, 1.7), wall_y + 0.6], -1)
    w = states.world
    segments = np.array(w.segments)
    segments[:, 4] = walls  # after the 4 arena walls
    seg_mask = np.zeros_like(w.segment_mask)
    seg_mask[:, :5] = True
    world = w.replace(
        segments=segments, segment_mask=seg_mask, circle_mask=np.zeros_like(w.circle_mask)
    )
    f32 = lambda x: np.asarray(x, np.float32)
    agents = states.agents.replace(
        pos=f32(start[:, None]),
        theta=f32(theta[:, None]),
        vel=np.zeros_like(states.agents.vel),
        goal=f32(np.stack([np.full(BATCH, 2.7), wall_y], -1)[:, None]),
    )
    return states.replace(world=world, agents=agents), walls


def test_wall_ahead_closed_loop(setup, loop):
    """Greedy drives into the wall; DWA never touches it (and often gets round it)."""
    _, params, reset, *_ = setup
    _, states = reset(jax.random.split(jax.random.PRNGKey(2), BATCH), params)
    states, walls = _wall_worlds(states)
    _, g_collided, _ = loop(states, False)
    success, collided, pos = loop(states, True)
    # the least gap between the robot's disc and its wall over the episode
    x, y = np.asarray(pos[..., 0]), np.asarray(pos[..., 1])
    dy = np.clip(y, walls[:, 1:2], walls[:, 3:4]) - y
    gap = np.sqrt((x - walls[:, 0:1]) ** 2 + dy**2).min(axis=1) - RADIUS
    print(
        f"\nwall ahead, {BATCH} worlds: greedy collided {float(np.mean(g_collided)):.2f}; "
        f"DWA collided {float(np.mean(collided)):.2f}, reached the goal "
        f"{float(np.mean(success)):.2f}, least gap {gap.min():.3f} m"
    )
    assert np.mean(np.asarray(g_collided)) > 0.5
    assert not np.any(np.asarray(collided))
    assert gap.min() > 0.03


def _rates(loop, states: EnvState) -> dict[str, tuple[float, float]]:
    """{"dwa" | "greedy": (success rate, collision rate)} of a closed loop."""
    out = {}
    for name, use_dwa in (("dwa", True), ("greedy", False)):
        success, collided, _ = loop(states, use_dwa)
        out[name] = (float(np.mean(success)), float(np.mean(collided)))
    return out


def test_beats_greedy_on_random_worlds(setup, loop):
    _, params, reset, *_ = setup
    _, states = reset(jax.random.split(jax.random.PRNGKey(0), BATCH), params)
    rates = _rates(loop, states)
    print(f"\nrandom obstacles, {BATCH} worlds (success, collision): {rates}")
    (s_dwa, c_dwa), (s_greedy, c_greedy) = rates["dwa"], rates["greedy"]
    # measured on these 64 worlds: DWA 0.98 / 0.00, greedy 0.70 / 0.30 (see the report)
    assert s_dwa >= s_greedy + 0.1
    assert c_dwa <= 0.05 and c_dwa < c_greedy


if __name__ == "__main__":
    # python tests/test_dwa.py [num_worlds]: the comparison on more worlds, two seeds
    num = int(sys.argv[1]) if len(sys.argv) > 1 else 256
    env, params = _default_env()
    reset = _batched_reset(env)
    run = _closed_loop(env, params)
    for seed in (0, 1):
        _, states = reset(jax.random.split(jax.random.PRNGKey(seed), num), params)
        for name, (s, c) in _rates(run, states).items():
            print(f"seed {seed}, {num} worlds, {name}: success {s:.3f} collision {c:.3f}")
