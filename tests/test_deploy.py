import json
import math
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.algorithms import make_algorithm
from jaxnav.deploy import ObservationBuilder, PolicyFileError, load_policy, resample_scan, shield
from jaxnav.deploy.policy import SUPPORTED_FORMATS, weights_sha256
from jaxnav.export import FORMAT_VERSION, export_policy


def test_deploy_imports_no_jax():
    code = (
        "import sys, jaxnav.deploy; bad = [m for m in ('jax', 'flax', 'optax', 'orbax') "
        "if m in sys.modules]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


DQN = ["algo=dqn", "env.actions=discrete11", "dqn.buffer_size=64"]
# PPO on a holonomic robot with the direction-keeping bound; its mean layer is scaled up
# by _export so that most means leave the unit disc (a fresh head's are ~0.01)
DISC = ["env.dynamics=holonomic", "ppo.action_bound=disc"]


def _export(tmp_path, overrides, seed=0):
    cfg = jaxnav.load_config(None, ["env.lidar.num_beams=12", "network.hidden=[16,16]", *overrides])
    env, params = jaxnav.make_env(cfg.env)
    algo = make_algorithm(cfg, env, params)
    state = jax.jit(algo.init)(jax.random.PRNGKey(seed))
    actor, stats = algo.policy_params(state)
    if cfg.ppo.action_bound == "disc":
        head = jax.tree_util.tree_map(lambda x: x * 300, actor["params"]["mean"])
        actor = {"params": {**actor["params"], "mean": head}}
    # non-trivial normalizer statistics
    stats = stats.replace(
        mean=jnp.linspace(-0.5, 0.5, env.obs_size), var=jnp.linspace(0.5, 2.0, env.obs_size)
    )
    path = export_policy(
        tmp_path / "policy", actor, stats, True, algo.policy_kind, cfg, env, cfg.algo
    )
    return algo, actor, stats, path, env


@pytest.mark.parametrize(
    "overrides",
    [
        [],  # PPO continuous
        ["env.actions=discrete5"],  # PPO categorical
        ["algo=sac"],  # SAC tanh-Gaussian
        ["network.lidar_encoder=conv", "env.observation.frame_stack=2"],  # circular conv encoder
        DQN,  # categorical over Q-values (the dueling heads folded)
        ["algo=td3", "td3.buffer_size=64"],  # deterministic tanh (DDPG: the same class)
        DISC,  # the mean scaled into the unit disc
    ],
    ids=["ppo", "ppo-discrete", "sac", "ppo-conv", "dqn", "td3", "ppo-disc"],
)
def test_numpy_policy_matches_jax(tmp_path, overrides):
    algo, actor, stats, path, env = _export(tmp_path, overrides)
    obs = np.random.default_rng(1).normal(size=(32, env.obs_size)).astype(np.float32) * 2
    want = np.asarray(algo.act(actor, stats, jnp.asarray(obs)))
    if overrides is DISC:  # the rule bites: most means were outside the disc
        n = np.linalg.norm(want, axis=-1)
        assert np.all(n <= 1 + 1e-6) and np.mean(n > 1 - 1e-5) > 0.5
    policy = load_policy(path)
    got = policy.act(obs)
    if env.num_actions is None:
        np.testing.assert_allclose(got, want, atol=1e-5)
    else:
        np.testing.assert_array_equal(got, want)
    assert policy.obs_dim == env.obs_size
    with np.load(path, allow_pickle=False) as f:
        assert "obs_mean" in f.files


def test_wrong_version_and_wrong_size_rejected(tmp_path):
    _, _, _, path, env = _export(tmp_path, [])
    policy = load_policy(path)
    with pytest.raises(ValueError, match=f"expects {env.obs_size}"):
        policy.act(np.zeros(env.obs_size + 1))
    meta = json.loads(path.with_suffix(".json").read_text())
    meta["format_version"] = 99
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError, match="format_version 99"):
        load_policy(path)


def _rewrite(path, arrays, meta):
    """Write a policy pair with a fresh sha256 (a file as an exporter would have written it)."""
    np.savez(path, **arrays)
    path.with_suffix(".json").write_text(json.dumps(dict(meta, sha256=weights_sha256(arrays))))


# format 2 -> format 1 (flax's automatic names), written out by hand
_V1_PREFIXES = {
    "actor/encoder/conv_": "actor/Encoder_0/Conv_",
    "actor/encoder/hidden_": "actor/Encoder_0/Dense_",
    "actor/mean/": "actor/Dense_0/",
    "actor/logits/": "actor/Dense_0/",
    "actor/raw_log_std/": "actor/Dense_1/",
}


def _v1_name(k):
    for new, old in _V1_PREFIXES.items():
        if k.startswith(new):
            return old + k[len(new) :]
    return k


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["env.actions=discrete5"],
        ["algo=sac"],
        ["network.lidar_encoder=conv", "env.observation.frame_stack=2"],
    ],
    ids=["ppo", "ppo-discrete", "sac", "ppo-conv"],
)
def test_format_1_files_still_load(tmp_path, overrides):
    _, _, _, path, env = _export(tmp_path, overrides)
    v2 = load_policy(path)
    assert v2.meta["format_version"] == FORMAT_VERSION == max(SUPPORTED_FORMATS) == 2
    arrays = {_v1_name(k): v for k, v in v2.w.items()}
    assert not any("encoder/" in k or "/mean/" in k or "/logits/" in k for k in arrays)
    old = tmp_path / "v1" / "policy.npz"
    old.parent.mkdir()
    _rewrite(old, arrays, dict(v2.meta, format_version=1))
    v1 = load_policy(old)
    assert sorted(v1.w) == sorted(v2.w)
    obs = np.random.default_rng(2).normal(size=(16, env.obs_size)).astype(np.float32) * 2
    np.testing.assert_array_equal(v1.act(obs), v2.act(obs))
    # a format-1 file with a weight no format-1 exporter wrote is refused
    _rewrite(old, {**arrays, "actor/Dense_7/bias": np.zeros(2, np.float32)}, v1.meta)
    with pytest.raises(PolicyFileError, match="unexpected weight 'actor/Dense_7/bias'"):
        load_policy(old)


def test_unknown_head_and_missing_weights_rejected(tmp_path):
    _, _, _, path, _ = _export(tmp_path, [])
    policy = load_policy(path)
    arrays, meta = dict(policy.w), policy.meta
    net = meta["network"]
    _rewrite(path, arrays, dict(meta, network=dict(net, policy="beta")))
    with pytest.raises(PolicyFileError, match="network.policy 'beta' is not a known head"):
        load_policy(path)
    _rewrite(path, arrays, dict(meta, network=dict(net, policy="categorical")))
    with pytest.raises(PolicyFileError, match="does not fit action.type 'continuous'"):
        load_policy(path)
    _rewrite(path, arrays, dict(meta, network=dict(net, activation="gelu")))
    with pytest.raises(PolicyFileError, match="network.activation 'gelu'"):
        load_policy(path)
    # the deploy side's hide_beyond_goal must be the one the policy trained with
    _rewrite(path, arrays, dict(meta, observation=dict(meta["observation"], hide_beyond_goal=45)))
    with pytest.raises(PolicyFileError, match=r"hide_beyond_goal 45 .*equal to env.*\(0.0\)"):
        load_policy(path)
    del arrays["actor/mean/bias"]
    _rewrite(path, arrays, meta)
    with pytest.raises(PolicyFileError, match=r"missing weights \['actor/mean/bias'\]"):
        load_policy(path)


def test_new_heads_state_their_rule_and_run_in_the_eval_controller(tmp_path):
    from jaxnav.eval.controller import load_controller
    from jaxnav.networks.distributions import deterministic_action

    for overrides in (DQN, ["algo=td3", "td3.buffer_size=64"]):
        algo, actor, stats, path, env = _export(tmp_path, overrides)
        policy = load_policy(path)
        assert policy.meta["network"]["policy"] == algo.policy_kind
        assert policy.meta["network"]["head_rule"]
        obs = np.random.default_rng(3).normal(size=(5, env.obs_size)).astype(np.float32)
        act = load_controller(str(path)).make(env.unwrapped)
        got = np.asarray(act(None, jnp.asarray(obs), None, None))
        np.testing.assert_allclose(got, policy.act(obs), atol=1e-5)
    with pytest.raises(ValueError, match="unknown policy head 'beta'"):
        deterministic_action("beta", jnp.zeros(2))


def test_physical_command_units(tmp_path):
    _, _, _, path, _ = _export(tmp_path, [])
    policy = load_policy(path)
    v, w = policy.command(np.zeros(policy.obs_dim))
    assert 0.0 <= v <= 0.22 + 1e-6 and abs(w) <= 2.84 + 1e-6


def _brute_force(ranges, angles, beam_angles, inc, max_range, range_min):
    out = np.full(len(beam_angles), max_range)
    for r, a in zip(ranges, angles):
        if np.isnan(r) or (np.isfinite(r) and r < range_min):
            continue
        val = max_range if np.isposinf(r) else (0.0 if np.isneginf(r) else min(r, max_range))
        d = (a - beam_angles + np.pi) % (2 * np.pi) - np.pi
        for k in np.where((d >= -inc / 2) & (d < inc / 2))[0]:
            out[k] = min(out[k], val)
    return out


@pytest.mark.parametrize(
    "n,angle_min,span",
    [
        (360, 0.0, 2 * math.pi),  # LDS-01: 0..2pi counter-clockwise
        (1080, -0.75 * math.pi, 1.5 * math.pi),  # Hokuyo UTM-30LX: 270 degrees
        (720, math.pi, -2 * math.pi),  # a clockwise scanner: negative increment
    ],
)
def test_laserscan_resampling_layouts(n, angle_min, span):
    rng = np.random.default_rng(n)
    ranges = rng.uniform(0.05, 5.0, n)
    ranges[rng.choice(n, 20)] = np.inf
    ranges[rng.choice(n, 20)] = np.nan
    ranges[rng.choice(n, 20)] = 0.0
    inc = span / n
    angle_min += 0.3 * inc  # keep readings off the sector edges (ties are float noise)
    beams = -math.pi + 2 * math.pi / 24 * np.arange(24)
    got = resample_scan(ranges, angle_min, inc, 0.12, 3.5 + 10, beams, True, 3.5)
    angles = angle_min + inc * np.arange(n)
    want = _brute_force(ranges, angles, beams, 2 * math.pi / 24, 3.5, 0.12)
    np.testing.assert_allclose(got, want, atol=1e-6)


def test_laserscan_special_values():
    beams = -math.pi + 2 * math.pi / 4 * np.arange(4)  # -pi, -pi/2, 0, pi/2
    inc = 2 * math.pi / 8
    # two readings per beam sector
    r = np.array([np.nan, np.nan, 1.0, 0.0, -np.inf, 2.0, np.inf, 9.0])
    got = resample_scan(r, -math.pi, inc, 0.1, 8.0, beams, True, 3.5)
    # sectors are [angle - pi/4, angle + pi/4): beam -pi sees NaN (ignored) and 9.0
    # (beyond range_max: free); -pi/2 sees NaN and 1.0; 0 sees 0.0 (invalid) and -inf
    # (too close: 0); pi/2 sees 2.0 and +inf (no return)
    np.testing.assert_allclose(got, [3.5, 1.0, 0.0, 2.0])


@pytest.mark.parametrize("hide", [0, 60], ids=["plain", "hide-beyond-goal"])
def test_observation_builder_reproduces_the_simulator(tmp_path, hide):
    """The robot-side builder, from the raw scan, goal and velocity, rebuilds the
    simulator's observation; with ``observation.hide_beyond_goal`` (policy.json) it
    hides the returns the simulator's HideBeyondGoal wrapper hides."""
    from jaxnav.wrappers import HideBeyondGoal

    over = ["env.observation.frame_stack=3", f"env.observation.hide_beyond_goal={hide}"]
    _, _, _, path, env = _export(tmp_path, over)
    bare, params = jaxnav.make_env(env.cfg, wrap=False)
    sim = HideBeyondGoal(bare, hide) if hide else bare
    obs, state = sim.reset(jax.random.PRNGKey(3), params)
    meta = load_policy(path).meta
    assert meta["observation"]["hide_beyond_goal"] == hide
    builder = ObservationBuilder(
        meta, radius=float(state.agents.radius[0]), max_v=float(state.agents.max_v[0])
    )
    step = jax.jit(sim.step)
    hidden = 0
    for t in range(4):
        a = state.agents
        pose = (float(a.pos[0, 0]), float(a.pos[0, 1]), float(a.theta[0]))
        goal = builder.goal_in_robot_frame(pose, np.asarray(a.goal[0]))
        built = builder.build(np.asarray(state.scans[0, -1]), goal, np.asarray(a.vel[0]))
        np.testing.assert_allclose(built, np.asarray(obs[0]), atol=1e-5)
        lo, hi = builder.slices["lidar"]
        seen = np.clip(np.asarray(state.scans[0]), builder.min_range, builder.max_range)
        hidden += int(np.sum(~np.isclose(built[lo:hi], seen.reshape(-1) / builder.max_range)))
        action = jnp.array([[0.5, 0.3 * (t - 1)]], jnp.float32)
        builder.record_action(np.asarray(action[0]))
        obs, state, *_ = step(jax.random.PRNGKey(t), state, action, params)
    assert (hidden > 0) == bool(hide)  # the edit was exercised


@pytest.mark.parametrize("m, k, kind", [(5, 3, False), (2, 4, False), (0, 2, False), (6, 4, True)])
def test_neighbor_slots_match_the_simulator(m, k, kind):
    """Tracked discs -> the neighbour block, against jaxnav.sim.observation's own; with
    ``kind`` the tracks carry a person column and the slots flag people 2, robots 1."""
    from jaxnav.deploy.neighbors import neighbor_slots
    from jaxnav.sim.observation import PEDESTRIAN_FLAG, ROBOT_FLAG, neighbor_features

    rng = np.random.default_rng(m + k)
    pose, vel, radius = (0.3, -0.2, 0.7), np.array([0.4, -0.1]), 0.25
    others = np.concatenate(
        [rng.uniform(-3, 3, (m, 2)), rng.uniform(-1, 1, (m, 2)), rng.uniform(0.2, 0.5, (m, 1))], 1
    )
    person = np.arange(m) % 2 == 1
    flag = np.where(person, PEDESTRIAN_FLAG, ROBOT_FLAG) if kind else np.ones(m)
    want, _ = neighbor_features(
        jnp.array([pose[:2]]),
        jnp.array([pose[2]]),
        jnp.array([radius]),
        jnp.array([vel]),
        jnp.asarray(others[None, :, :2]),
        jnp.asarray(others[None, :, 2:4]),
        jnp.asarray(others[None, :, 4]),
        jnp.ones((1, m), bool),
        k,
        jnp.asarray(flag[None], jnp.float32),
    )
    tracks = np.concatenate([others, person[:, None]], 1) if kind else others
    got = neighbor_slots(pose, tuple(vel), radius, tracks, k, neighbor_kind=kind)
    np.testing.assert_allclose(got.reshape(-1), np.asarray(want[0]), atol=1e-5)
    if kind:  # both kinds made it into the slots, and the flags are 2 and 1 (not 0/1)
        assert set(got[:, 5]) == {ROBOT_FLAG, PEDESTRIAN_FLAG}
        # a policy trained without the kind sees every tracked disc as 1
        plain = neighbor_slots(pose, tuple(vel), radius, tracks, k)
        np.testing.assert_array_equal(plain[:, 5], 1.0)
        np.testing.assert_array_equal(plain[:, :5], got[:, :5])


def test_neighbor_slots_reject_a_wrong_track_width():
    from jaxnav.deploy.neighbors import neighbor_slots

    with pytest.raises(ValueError, match="others has 4 columns"):
        neighbor_slots((0.0, 0.0, 0.0), (0.0, 0.0), 0.2, np.zeros((3, 4)), 2)


def test_observation_builder_refuses_a_robot_outside_the_trained_range():
    from jaxnav.deploy import load_policy

    meta = load_policy("multirobot-anyn").meta  # radius 0.2-0.8 m, top speed 0.5-1.5 m/s
    b = ObservationBuilder(meta, radius=0.3, max_v=0.5)
    assert (b.radius, b.max_v) == (0.3, 0.5)
    assert ObservationBuilder(meta).max_v == 1.5  # unset: the top of the range
    with pytest.raises(ValueError, match=r"max_v: 2.0 m/s is outside .* \[0.5, 1.5\] m/s"):
        ObservationBuilder(meta, max_v=2.0)
    with pytest.raises(ValueError, match="radius: 0.0 m is outside"):
        ObservationBuilder(meta, radius=0.0)


@pytest.mark.parametrize(
    ("dynamics", "kind", "scenario"),
    # CADRL radii differ per robot; equal burgers on a ring would tie in gap (the slot
    # order of a tie is float rounding), so they cross at random instead
    # the diff-drive robots also see two pedestrians, told apart (neighbor_kind): the
    # tracks then carry a person column
    [("cadrl", "holonomic", "circle-swap"), ("turtlebot3_burger", "diff", "crossings")],
)
def test_observation_builder_reproduces_a_multi_robot_observation(
    tmp_path, dynamics, kind, scenario
):
    """Robots seeing each other: the robot-side builder, given the others' tracks
    (odometry-frame pose, velocity, radius), rebuilds the simulator's observation."""
    from jaxnav.sim.dynamics import world_velocity

    over = ["env.num_agents=4", f"env.dynamics={dynamics}", "env.observation.num_neighbors=2"]
    peds = kind == "diff"
    if peds:
        over += [
            "env.scenario.max_pedestrians=2",
            "env.scenario.num_pedestrians=[2,2]",
            "env.observation.neighbor_kind=true",
            "env.observation.num_neighbors=3",
        ]
    _, _, _, path, env = _export(tmp_path, [*over, f"env.scenario.name={scenario}"])
    bare, params = jaxnav.make_env(env.cfg, wrap=False)
    obs, state = bare.reset(jax.random.PRNGKey(1), params)
    step = jax.jit(bare.step)
    meta = load_policy(path).meta
    assert meta["observation"]["neighbor_kind"] is peds
    lo = meta["observation"]["slices"]["neighbors"][0]
    flags = set()
    for t in range(3):
        a = state.agents
        world_vel = np.asarray(world_velocity(a.vel, a.theta, kind))
        tracks = np.concatenate([np.asarray(a.pos), world_vel, np.asarray(a.radius)[:, None]], 1)
        if peds:
            p = state.peds
            people = np.concatenate(
                [np.asarray(p.pos), np.asarray(p.vel), np.asarray(p.radius)[:, None]], 1
            )
            tracks = np.concatenate(
                [
                    np.pad(tracks, ((0, 0), (0, 1))),  # robots: person column 0
                    np.pad(people, ((0, 0), (0, 1)), constant_values=1.0),
                ]
            )
        flags |= set(np.asarray(obs[:, lo + 5 :: 6]).ravel().tolist())
        for i in range(4):
            builder = ObservationBuilder(meta, radius=float(a.radius[i]), max_v=float(a.max_v[i]))
            builder.prev_action = np.asarray(state.prev_action[i])
            pose = (float(a.pos[i, 0]), float(a.pos[i, 1]), float(a.theta[i]))
            goal = builder.goal_in_robot_frame(pose, np.asarray(a.goal[i]))
            slots = builder.neighbors_from_tracks(
                pose, np.asarray(a.vel[i]), np.delete(tracks, i, 0)
            )
            built = builder.build(np.asarray(state.scans[i, -1]), goal, np.asarray(a.vel[i]), slots)
            np.testing.assert_allclose(built, np.asarray(obs[i]), atol=1e-4)
        action = jnp.tile(jnp.array([[0.6, 0.2 * t]], jnp.float32), (4, 1))
        obs, state, *_ = step(jax.random.PRNGKey(t), state, action, params)
    assert flags <= {0.0, 1.0, 2.0} and (2.0 in flags) is peds  # people made it into slots


def test_shield_stops_forward_but_allows_turning():
    beams = np.linspace(-math.pi, math.pi, 36, endpoint=False)
    ranges = np.full(36, 3.0)
    ranges[18] = 0.15  # straight ahead
    res = shield(0.2, 1.0, ranges, beams, 0.0, 0.22, 2.84)
    assert res.stopped and res.v == 0.0 and res.w == 1.0 and "0.15 m ahead" in res.reason
    res = shield(0.2, 5.0, np.full(36, 3.0), beams, 0.0, 0.22, 2.84)
    assert not res.stopped and res.w == 2.84 and "clamped" in res.reason
    ranges = np.full(36, 3.0)
    ranges[0] = 0.1  # behind: no stop
    assert not shield(0.2, 0.0, ranges, beams, 0.0, 0.22, 2.84).stopped


@pytest.mark.parametrize(
    "overrides,v1",
    [
        ([], False),
        (["env.actions=discrete5"], False),
        (["algo=sac"], False),
        (["network.activation=silu"], False),
        (["algo=sac"], True),
        (DQN, False),
        (["algo=td3", "td3.buffer_size=64"], False),
        (DISC, False),
    ],
    ids=["ppo", "ppo-discrete", "sac", "silu", "sac-format-1", "dqn", "td3", "ppo-disc"],
)
def test_onnx_parity(tmp_path, overrides, v1):
    ort = pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from jaxnav.onnx_export import to_onnx

    _, _, _, path, env = _export(tmp_path, overrides)
    if v1:
        policy = load_policy(path)
        arrays = {_v1_name(k): v for k, v in policy.w.items()}
        _rewrite(path, arrays, dict(policy.meta, format_version=1))
    model = to_onnx(path)
    sess = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    for batch in (1, 7):  # the batch dimension is dynamic
        obs = np.random.default_rng(batch).normal(size=(batch, env.obs_size)).astype(np.float32)
        (got,) = sess.run(None, {"obs": obs})
        want = load_policy(path).act(obs)
        if env.num_actions is None:
            np.testing.assert_allclose(got, want, atol=1e-5)
        else:
            np.testing.assert_array_equal(got, want)
