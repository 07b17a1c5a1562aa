"""The permutation-invariant neighbour encoders (``network.neighbors``): set properties,
any number of slots, and the same outputs from flax, NumPy deploy and ONNX."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.algorithms import make_algorithm
from jaxnav.deploy import load_policy
from jaxnav.deploy.neighbors import encode_neighbors
from jaxnav.eval.controller import load_controller
from jaxnav.export import export_policy
from jaxnav.networks import Encoder, RunningStats, encoder_kwargs
from jaxnav.networks.neighbors import NeighborEncoder

KINDS = [("deepsets", "sum"), ("deepsets", "mean"), ("deepsets", "max"), ("attention", "mean")]


def _slots(rng, batch: int, k: int, valid_p: float = 0.6) -> np.ndarray:
    """Random (batch, k, 6) slots; invalid ones all zero (as the simulator pads); a
    valid slot's flag is 1 (a robot) or 2 (a pedestrian, ``neighbor_kind``)."""
    s = rng.normal(size=(batch, k, 6)).astype(np.float32) * 2
    valid = rng.random((batch, k)) < valid_p
    valid[0] = False  # a robot with no neighbour at all
    s[..., 5] = valid * rng.integers(1, 3, (batch, k))
    s[~valid] = 0.0
    return s


@pytest.mark.parametrize("kind, pool", KINDS)
def test_set_encoder_properties_and_numpy_reference(kind, pool):
    enc = NeighborEncoder(kind, (8, 5), "tanh", pool)
    rng = np.random.default_rng(0)
    s3 = _slots(rng, 16, 3)
    params = enc.init(jax.random.PRNGKey(0), jnp.asarray(s3))
    f = jax.jit(enc.apply)
    out = np.asarray(f(params, jnp.asarray(s3)))
    assert out.shape == (16, 5)
    np.testing.assert_array_equal(out[0], 0.0)  # no valid neighbour: 0
    # permuting the slots changes nothing
    perm = np.asarray(f(params, jnp.asarray(s3[:, ::-1])))
    np.testing.assert_allclose(perm, out, atol=1e-6)
    # nor do more padded slots (K = 3 -> 6: the encoder is K-agnostic)
    s6 = np.concatenate([s3, np.zeros((16, 3, 6), np.float32)], axis=1)
    np.testing.assert_allclose(np.asarray(f(params, jnp.asarray(s6))), out, atol=1e-6)
    # nor the features of a padded slot: masked by its flag
    junk = s6.copy()
    junk[:, 3:, :5] = 7.0
    np.testing.assert_allclose(np.asarray(f(params, jnp.asarray(junk))), out, atol=1e-6)
    # the NumPy deploy computation, an independent implementation, with K = 3 and 6
    w = {
        f"actor/encoder/neighbors/{layer}/{p}": np.asarray(v)
        for layer, d in params["params"].items()
        for p, v in d.items()
    }
    act = lambda x: np.tanh(x)
    for s in (s3, s6, junk):
        ref = encode_neighbors(s, w, kind, 2, pool, act)
        np.testing.assert_allclose(ref, out, atol=1e-5)


def test_deepsets_mean_by_hand():
    """One phi layer, identity-like: the mean of tanh(W x + b) over valid slots."""
    enc = NeighborEncoder("deepsets", (2,), "tanh", "mean")
    s = np.zeros((1, 3, 6), np.float32)
    s[0, 0] = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    s[0, 1] = [0.0, 2.0, 0.0, 0.0, 0.0, 1.0]
    kernel = np.zeros((6, 2), np.float32)
    kernel[0, 0], kernel[1, 1] = 0.5, 0.25
    params = {"params": {"phi_0": {"kernel": kernel, "bias": np.zeros(2, np.float32)}}}
    out = np.asarray(enc.apply(params, jnp.asarray(s)))
    np.testing.assert_allclose(out[0], [np.tanh(0.5) / 2, np.tanh(0.5) / 2], atol=1e-6)


def test_flat_encoder_is_unchanged(small_cfg):
    """network.neighbors=flat adds no setting and no parameter (bit-identical)."""
    env, _ = jaxnav.make_env(small_cfg.env, wrap=False)
    enc = encoder_kwargs(small_cfg.network, env.layout)
    assert set(enc) == {"hidden", "activation", "lidar", "conv_channels", "conv_kernel"}
    p = Encoder(**enc).init(jax.random.PRNGKey(0), jnp.zeros((env.obs_size,)))
    assert sorted(p["params"]) == ["hidden_0", "hidden_1"]


K_TRAIN = 2
NET = [
    "env.lidar.num_beams=8",
    "env.num_agents=3",
    "env.num_worlds=2",
    f"env.observation.num_neighbors={K_TRAIN}",
    "network.hidden=[16,16]",
    "network.neighbor_hidden=[8,8]",
]


def _obs(rng, batch: int, start: int, k: int) -> np.ndarray:
    head = rng.normal(size=(batch, start)).astype(np.float32) * 2
    return np.concatenate([head, _slots(rng, batch, k).reshape(batch, -1)], axis=1)


@pytest.fixture(scope="module", params=["ppo-deepsets", "sac-attention"])
def exported(request, tmp_path_factory):
    algo_name, kind = request.param.split("-")
    cfg = jaxnav.load_config(
        None, [*NET, f"algo={algo_name}", f"network.neighbors={kind}", "sac.buffer_size=64"]
    )
    env, params = jaxnav.make_env(cfg.env)
    algo = make_algorithm(cfg, env, params)
    actor = jax.jit(algo.actor.init)(jax.random.PRNGKey(0), jnp.zeros((env.obs_size,)))
    stats = RunningStats.create((env.obs_size,))
    # non-trivial statistics (the neighbour block's are ignored: the set encoder reads
    # it un-normalized); a head large enough that actions are not all near 0
    stats = stats.replace(
        mean=jnp.linspace(-0.5, 0.5, env.obs_size), var=jnp.linspace(0.5, 2.0, env.obs_size)
    )
    actor = jax.tree_util.tree_map_with_path(
        lambda p, x: x * 10 if "mean" in jax.tree_util.keystr(p) else x, actor
    )
    out = tmp_path_factory.mktemp(request.param)
    path = export_policy(out / "policy", actor, stats, True, algo.policy_kind, cfg, env, cfg.algo)
    return algo, actor, stats, path, env, cfg


def _flax_act(algo, actor, stats, env, obs):
    """The learner's own act at any number of slots (stats padded like deploy's)."""
    start = env.layout.slices["neighbors"][0]
    pad = obs.shape[1] - env.obs_size
    s = stats.replace(
        mean=jnp.concatenate([stats.mean, jnp.zeros(pad)]),
        var=jnp.concatenate([stats.var, jnp.ones(pad)]),
    )
    assert start + 6 * K_TRAIN == env.obs_size
    return np.asarray(jax.jit(algo.act)(actor, s, jnp.asarray(obs)))


@pytest.mark.parametrize("k", [K_TRAIN, 5])
def test_numpy_deploy_matches_flax_at_any_k(exported, k):
    algo, actor, stats, path, env, _ = exported
    start = env.layout.slices["neighbors"][0]
    obs = _obs(np.random.default_rng(k), 32, start, k)
    want = _flax_act(algo, actor, stats, env, obs)
    assert np.abs(want).max() > 0.1  # the comparison is not of near-zero actions
    policy = load_policy(path)
    np.testing.assert_allclose(policy.act(obs), want, atol=1e-5)
    with pytest.raises(ValueError, match="expects"):
        policy.act(obs[:, :-1])  # not whole slots


@pytest.mark.parametrize("k", [K_TRAIN, 5])
def test_onnx_matches_numpy_at_any_k(exported, k):
    ort = pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from jaxnav.onnx_export import to_onnx

    _, _, _, path, env, _ = exported
    start = env.layout.slices["neighbors"][0]
    obs = _obs(np.random.default_rng(10 + k), 32, start, k)
    sess = ort.InferenceSession(str(to_onnx(path, path.with_name(f"k{k}.onnx"))))
    (got,) = sess.run(None, {"obs": obs})
    np.testing.assert_allclose(got, load_policy(path).act(obs), atol=1e-5)


def test_evaluation_runs_a_policy_file_with_more_neighbours(exported):
    _, _, _, path, env, cfg = exported
    loaded = load_controller(str(path))
    more = jaxnav.load_config(None, [*NET, "env.observation.num_neighbors=4"]).env
    env4, params4 = jaxnav.make_env(more, wrap=False)
    assert loaded.expected_size(env4) == env4.obs_size == env.obs_size + 12
    obs, state = jax.jit(env4.reset)(jax.random.PRNGKey(0), params4)
    act = loaded.make(env4)
    a = jax.jit(act)(jax.random.PRNGKey(1), obs, state, params4)
    np.testing.assert_allclose(np.asarray(a), load_policy(path).act(np.asarray(obs)), atol=1e-5)


def test_q_critic_finds_the_neighbour_block_before_the_action():
    """SAC's Q(s, a) appends the action after the neighbour slots: more (padded) slots
    give the same value, and the action still counts."""
    from jaxnav.networks import QCritic

    enc = {
        "hidden": (8,),
        "activation": "tanh",
        "lidar": None,
        "conv_channels": (),
        "conv_kernel": 3,
        "neighbors": "attention",
        "neighbor_block": (4, 0),
        "neighbor_hidden": (6,),
        "neighbor_pool": "mean",
    }
    rng = np.random.default_rng(3)
    obs2 = _obs(rng, 8, 4, 2)
    obs5 = np.concatenate([obs2, np.zeros((8, 18), np.float32)], axis=1)
    act = rng.normal(size=(8, 2)).astype(np.float32)
    q = QCritic(enc)
    params = q.init(jax.random.PRNGKey(0), jnp.asarray(obs2), jnp.asarray(act))
    apply = jax.jit(q.apply)
    q2 = np.asarray(apply(params, jnp.asarray(obs2), jnp.asarray(act)))
    q5 = np.asarray(apply(params, jnp.asarray(obs5), jnp.asarray(act)))
    np.testing.assert_allclose(q5, q2, atol=1e-6)
    other = np.asarray(apply(params, jnp.asarray(obs2), jnp.asarray(act + 1.0)))
    assert np.abs(other - q2).max() > 1e-4


def test_raw_neighbors_takes_host_statistics():
    """Export hands in NumPy statistics (a restored checkpoint's): the neighbour block
    becomes the identity either way, the rest is kept."""
    from jaxnav.networks.neighbors import raw_neighbors

    stats = RunningStats(np.full(8, 2.0, np.float32), np.full(8, 3.0, np.float32), np.float32(5))
    out = raw_neighbors(stats, (2, 8))
    np.testing.assert_array_equal(np.asarray(out.mean), [2, 2, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(np.asarray(out.var), [3, 3, 1, 1, 1, 1, 1, 1])
