"""The goal frame (jaxnav.deploy.goal_frame): turning an observation by whole beam steps
is the simulator's observation of the robot turned, and the policy, export and
evaluation carry it."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.deploy.goal_frame import (
    frame_steps,
    from_goal_frame,
    in_goal_frame,
    supports,
    to_goal_frame,
)
from jaxnav.sim.observation import ObsLayout, build_observation, neighbor_features
from jaxnav.sim.raycast import beam_offsets, cast_rays

BEAMS, K = 12, 3
LAYOUT = ObsLayout(BEAMS, 2, K)  # two stacked frames: each is rolled
SLICES = LAYOUT.slices
STEP = 2 * math.pi / BEAMS
SEGMENTS = jnp.asarray([[-2.0, -1.5, 3.0, -1.5], [2.5, -2.0, 2.5, 3.0]])
CIRCLES = jnp.asarray([[1.0, 1.2, 0.3], [-1.5, 0.8, 0.5]])


def observe(theta: float, prev_world: np.ndarray) -> np.ndarray:
    """The simulator's (1, D) observation of one robot with heading ``theta`` in a fixed
    world: walls, pillars, two moving discs and a goal."""
    pos, vel = jnp.asarray([[0.2, 0.1]]), jnp.asarray([[0.3, -0.2]])
    th = jnp.asarray([theta])
    angles = th[0] + beam_offsets(BEAMS, 2 * math.pi)
    scan = cast_rays(pos[0], angles, SEGMENTS, CIRCLES, 4.0)
    older = cast_rays(pos[0] - vel[0] * 0.2, angles, SEGMENTS, CIRCLES, 4.0)
    others = jnp.asarray([[[-0.8, -0.6], [1.5, -0.4]]])
    slots, _ = neighbor_features(
        pos,
        th,
        jnp.asarray([0.3]),
        vel,
        others,
        jnp.asarray([[[0.1, 0.4], [-0.5, 0.0]]]),
        jnp.asarray([[0.3, 0.4]]),
        jnp.asarray([[True, True]]),
        K,
    )
    body = lambda v: np.asarray(
        [
            v[0] * math.cos(theta) + v[1] * math.sin(theta),
            -v[0] * math.sin(theta) + v[1] * math.cos(theta),
        ]
    )
    obs = build_observation(
        jnp.stack([older, scan])[None],
        0.1,
        4.0,
        pos,
        th,
        jnp.asarray([[2.0, 2.5]]),
        jnp.asarray(body(np.asarray(vel[0]) / 1.2))[None],
        jnp.asarray(body(prev_world))[None],
        jnp.asarray([0.3]),
        jnp.asarray([1.2]),
        slots,
    )
    return np.asarray(obs)


@pytest.mark.parametrize("k", [1, 5, 11])
def test_turning_by_beam_steps_is_seeing_the_robot_turned(k):
    prev = np.asarray([0.3, -0.5])  # small: it stays in the action box when turned
    obs = observe(0.4, prev)
    turned = to_goal_frame(obs, np.asarray([k]), SLICES, BEAMS)
    np.testing.assert_allclose(turned, observe(0.4 + k * STEP, prev), atol=2e-5)


def test_frame_steps_bring_the_goal_to_the_bearing_within_half_a_step():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(64, LAYOUT.size)).astype(np.float32)
    phi = rng.uniform(-math.pi, math.pi, 64)
    g = SLICES["goal"][0]
    obs[:, g + 1], obs[:, g + 2] = np.cos(phi), np.sin(phi)
    for bearing in (0.0, math.radians(30), math.radians(-150)):
        k = frame_steps(obs, SLICES, BEAMS, bearing)
        assert k.min() >= 0 and k.max() < BEAMS
        seen = to_goal_frame(obs, k, SLICES, BEAMS)
        off = np.angle(np.exp(1j * (np.arctan2(seen[:, g + 2], seen[:, g + 1]) - bearing)))
        assert np.abs(off).max() <= STEP / 2 + 1e-5
        np.testing.assert_allclose(seen[:, g], obs[:, g])  # the distance is kept


def test_actions_turn_back_inside_the_box_keeping_their_direction():
    a = np.asarray([[1.0, 1.0], [0.3, -0.2], [-1.0, 0.5]])
    k = np.asarray([1, 3, 7])
    back = from_goal_frame(a, k, BEAMS)
    assert np.all(np.abs(back) <= 1.0 + 1e-6)
    turn = np.angle((back[:, 0] + 1j * back[:, 1]) / (a[:, 0] + 1j * a[:, 1]))
    np.testing.assert_allclose(np.angle(np.exp(1j * (turn - k * STEP))), 0.0, atol=1e-6)
    # the speed the simulator makes of it: min(|a|, 1)
    np.testing.assert_allclose(np.linalg.norm(back, axis=1), [1.0, np.hypot(0.3, 0.2), 1.0])


def test_a_network_in_the_goal_frame_is_equivariant_and_numpy_matches_jax():
    """Any network (here an arbitrary function) run in the goal frame gives the same
    world-frame action for the robot turned by a beam step."""
    w = np.random.default_rng(1).normal(size=(LAYOUT.size, 2)).astype(np.float32) * 0.1
    obs_a, obs_b = observe(0.4, np.zeros(2)), observe(0.4 + 3 * STEP, np.zeros(2))
    bearing = math.radians(30)
    a = in_goal_frame(lambda x: np.tanh(x @ w), obs_a, SLICES, BEAMS, bearing)
    b = in_goal_frame(lambda x: np.tanh(x @ w), obs_b, SLICES, BEAMS, bearing)
    turn = lambda v, ang: (
        v @ np.asarray([[math.cos(ang), math.sin(ang)], [-math.sin(ang), math.cos(ang)]])
    )
    np.testing.assert_allclose(turn(b, 3 * STEP), a, atol=1e-5)  # b's body frame is turned
    wj = jnp.asarray(w)
    aj = in_goal_frame(lambda x: jnp.tanh(x @ wj), jnp.asarray(obs_a), SLICES, BEAMS, bearing, jnp)
    np.testing.assert_allclose(np.asarray(aj), a, atol=1e-5)


def test_only_holonomic_continuous_policies_with_a_full_circle_lidar():
    assert supports("holonomic", "continuous", 2 * math.pi)
    assert not supports("diff", "continuous", 2 * math.pi)
    assert not supports("holonomic", "discrete11", 2 * math.pi)
    assert not supports("holonomic", "continuous", math.pi)
    with pytest.raises(ValueError, match="cannot turn"):
        to_goal_frame(np.zeros((1, 4)), np.zeros(1, int), {"lidar": (0, 2), "map": (2, 4)}, 2)


def _shipped_with_frame(section):
    """The shipped multi-robot policy, its policy.json given ``goal_frame: section``."""
    from tests.holonomic_obs import shipped_policy

    return shipped_policy(lambda meta: meta.update(goal_frame=section))


def test_deploy_policy_runs_its_network_in_the_goal_frame():
    from jaxnav.deploy.policy import PolicyFileError
    from jaxnav.deploy.velocity_filter import filter_velocity

    pol = _shipped_with_frame({"bearing_deg": 30.0})
    assert pol.goal_frame == pytest.approx(math.radians(30.0))
    o = pol.meta["observation"]
    sl, beams = o["slices"], o["num_beams"]
    rng = np.random.default_rng(2)
    obs = np.zeros((4, pol.obs_dim), np.float32)
    obs[:, slice(*sl["lidar"])] = rng.uniform(0.2, 1.0, (4, beams))
    phi = rng.uniform(-math.pi, math.pi, 4)
    g = sl["goal"][0]
    obs[:, g : g + 3] = np.stack([np.full(4, 3.0), np.cos(phi), np.sin(phi)], 1)
    obs[:, slice(*sl["self"])] = (0.3, 1.0)
    want = in_goal_frame(pol.raw_action, obs, sl, beams, math.radians(30.0))
    np.testing.assert_allclose(pol.network_action(obs), want, atol=1e-6)
    np.testing.assert_allclose(pol.network_action(obs[0]), want[0], atol=1e-6)
    angles = (o["lidar_angle_min"] + o["lidar_angle_increment"] * np.arange(beams)).astype(
        np.float32
    )
    filt, _ = filter_velocity(obs, want, sl, angles, o["lidar_max_range"], pol.velocity_filter)
    np.testing.assert_allclose(pol.act(obs), filt, atol=1e-6)
    for bad in ({"bearing_deg": "30"}, {"bearing_deg": float("inf")}, 30.0, {}):
        with pytest.raises(PolicyFileError, match="goal_frame must be"):
            _shipped_with_frame(bad)


def test_a_diff_drive_policy_cannot_take_a_goal_frame(tiny_policy, tmp_path):
    import json
    import shutil

    from jaxnav.deploy import load_policy
    from jaxnav.deploy.policy import PolicyFileError

    path = tmp_path / "policy.npz"
    shutil.copy(tiny_policy, path)
    meta = json.loads(tiny_policy.with_suffix(".json").read_text())
    assert meta["action"]["kinematics"] == "diff"
    meta["goal_frame"] = {"bearing_deg": 0.0}
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError, match="goal_frame needs a holonomic robot"):
        load_policy(path)


def test_eval_cli_goal_frame_choices():
    from jaxnav.config import ConfigError
    from jaxnav.eval.cli import with_goal_frame
    from jaxnav.eval.controller import load_controller

    orca = load_controller(baseline="orca")
    assert with_goal_frame(orca, "30") is orca  # baselines plan in the world frame
    shipped = load_controller(policy="multirobot-anyn")
    assert with_goal_frame(shipped, "policy") is shipped
    on = with_goal_frame(shipped, "30")
    assert on.goal_frame == pytest.approx(math.radians(30)) and on.name.endswith("+frame30")
    assert with_goal_frame(on, "off").goal_frame is None
    for bad in ("north", "nan"):
        with pytest.raises(ConfigError, match="expected policy, off or a bearing"):
            with_goal_frame(shipped, bad)


def test_the_evaluation_runs_what_the_robot_runs():
    """The evaluation's JAX controller (goal frame, open-space rule, then the filter)
    gives the NumPy deploy policy's actions on the simulator's own observations."""
    import dataclasses

    import jax

    import jaxnav
    from jaxnav.config import SensorConfig
    from jaxnav.deploy.open_space import open_space
    from jaxnav.eval.cli import with_goal_frame, with_open_space
    from jaxnav.eval.controller import load_controller

    framed = with_goal_frame(load_controller(policy="multirobot-anyn"), "30")
    loaded = with_open_space(framed, "1.0:0.1")
    scenario = dataclasses.replace(loaded.env.scenario, mix=(), max_pedestrians=0)
    cfg = dataclasses.replace(
        loaded.env, num_agents=4, agents_range=None, sensors=SensorConfig(), scenario=scenario
    )
    env, params = jaxnav.make_env(cfg)
    key = jax.random.PRNGKey(3)
    obs, state = jax.jit(env.reset)(key, params)
    bare_state = jaxnav.wrappers.innermost_state(state)
    got = jax.jit(loaded.controller(env.unwrapped))(key, obs, bare_state, params)
    assert np.asarray(obs)[:, -6 * 6 + 5].min() > 0.5  # each robot sees a neighbour
    from tests.holonomic_obs import shipped_policy

    robot = shipped_policy(
        lambda m: m.update(goal_frame={"bearing_deg": 30.0}, open_space=loaded.open_space.to_dict())
    )
    assert robot.open_space == loaded.open_space
    want = robot.act(np.asarray(obs))
    np.testing.assert_allclose(np.asarray(got), want, atol=1e-4)
    # some robots drive straight and some run the network, so both paths are compared
    o = robot.meta["observation"]
    angles = o["lidar_angle_min"] + o["lidar_angle_increment"] * np.arange(o["num_beams"])
    _, clear = open_space(
        np.asarray(obs), want, o["slices"], angles, o["lidar_max_range"], loaded.open_space
    )
    assert 0 < clear.sum() < len(clear), clear
