"""The shared replay (n-step, prioritization), the DQN / TD3 / DDPG targets and
schedules as pure functions against hand or NumPy references, then probe environments
with known answers for each learner (tiny networks: compile time dominates)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.algorithms import make_algorithm
from jaxnav.algorithms.dqn.train import DQN, dqn_target, huber
from jaxnav.algorithms.off_policy import linear_or_exponential, polyak
from jaxnav.algorithms.replay import ReplayBuffer, Transition, nstep, per_beta
from jaxnav.algorithms.td3.train import TD3, smoothed_action, td3_target
from jaxnav.config import ConfigError
from jaxnav.networks import CategoricalActor, QNetwork, fold_dueling
from jaxnav.sim.reward import TERMS
from tests.probe_envs import ProbeEnv

# -- n-step returns --------------------------------------------------------------------


def _nstep_reference(r, term, bound, gamma):
    """Loop-by-loop n-step fold of one agent's window (oldest first)."""
    ret, disc = 0.0, 1.0
    for k in range(len(r)):
        ret += disc * r[k]
        disc *= gamma
        if bound[k]:
            return ret, disc, bool(term[k]), k
    return ret, disc, bool(term[-1]), len(r) - 1


def test_nstep_matches_a_loop_reference():
    n, m, g = 4, 64, 0.9
    rng = np.random.default_rng(0)
    r = rng.normal(size=(n, m)).astype(np.float32)
    bound = rng.random((n, m)) < 0.3
    term = bound & (rng.random((n, m)) < 0.5)  # the other boundaries are timeouts
    nxt = rng.normal(size=(n, m, 3)).astype(np.float32)
    w = Transition(
        obs=jnp.zeros((n, m, 3)),
        action=jnp.zeros((n, m), jnp.int32),
        reward=jnp.asarray(r),
        term=jnp.asarray(term),
        boundary=jnp.asarray(bound),
        next_obs=jnp.asarray(nxt),
        active=jnp.ones((n, m), bool),
    )
    out = jax.jit(nstep, static_argnums=1)(w, g)
    for j in range(m):
        ret, disc, t, e = _nstep_reference(r[:, j], term[:, j], bound[:, j], g)
        assert float(out.reward[j]) == pytest.approx(ret, rel=1e-5, abs=1e-5)
        assert float(out.discount[j]) == pytest.approx(disc, rel=1e-6)
        assert bool(out.term[j]) == t  # a timeout (boundary, not term) bootstraps
        np.testing.assert_allclose(np.asarray(out.next_obs[j]), nxt[e, j])


# -- prioritized replay ----------------------------------------------------------------


def test_prioritized_sampling_probabilities_and_weights():
    buf = ReplayBuffer.create(8, {"x": jnp.zeros(())}, prioritized=True)
    buf = buf.add({"x": jnp.arange(4.0)})  # 4 filled slots, all at max priority 1
    np.testing.assert_allclose(np.asarray(buf.probabilities())[:4], 0.25)
    td = jnp.array([0.0, 1.0, 3.0, 0.0])
    buf = buf.update_priorities(jnp.arange(4), td, alpha=1.0, eps=1.0)  # p = |td| + 1
    p = np.array([1.0, 2.0, 4.0, 1.0]) / 8.0
    np.testing.assert_allclose(np.asarray(buf.probabilities()), [*p, 0, 0, 0, 0], rtol=1e-6)
    assert float(buf.max_priority) == 4.0
    # sampled frequencies follow the priorities; empty slots are never drawn
    sample = jax.jit(lambda k: buf.sample(k, 512, 0.5))
    counts = np.zeros(8)
    for i in range(8):
        data, idx, w = sample(jax.random.PRNGKey(i))
        np.testing.assert_array_equal(np.asarray(data["x"]), np.asarray(idx, np.float32))
        counts += np.bincount(np.asarray(idx), minlength=8)
    np.testing.assert_allclose(counts[:4] / counts.sum(), p, atol=0.02)
    assert counts[4:].sum() == 0
    # importance weights (N P(i))^-beta over the largest one (the rarest slot)
    want = (4 * p[np.asarray(idx)]) ** -0.5 / (4 * p.min()) ** -0.5
    np.testing.assert_allclose(np.asarray(w), want, rtol=1e-5)
    # a new transition enters at the largest priority seen
    buf = buf.add({"x": jnp.array([9.0, 10.0])}, valid=jnp.array([True, False]))
    assert float(buf.priority[4]) == 4.0  # a masked one (a finished agent) is never drawn
    assert float(buf.priority[5]) == 0.0 and float(buf.probabilities()[5]) == 0.0
    _, _, w = buf.sample(jax.random.PRNGKey(0), 64, 1.0)
    assert float(w.max()) <= 1.0 and float(w.min()) > 0.0
    b = [float(per_beta(0.4, jnp.int32(s), 1000)) for s in (0, 500, 1000, 5000)]
    assert b == pytest.approx([0.4, 0.7, 1.0, 1.0])


def test_uniform_sampling_has_unit_weights():
    buf = ReplayBuffer.create(4, {"x": jnp.zeros(())}).add({"x": jnp.arange(2.0)})
    _, idx, w = buf.sample(jax.random.PRNGKey(0), 64)
    assert set(np.unique(np.asarray(idx))) == {0, 1} and np.all(np.asarray(w) == 1.0)
    assert buf.update_priorities(idx, jnp.ones(64), 0.6, 1e-3) is buf


@pytest.mark.parametrize("prioritized", [False, True])
def test_buffer_shardings_split_transitions_and_replicate_the_rest(prioritized):
    """The mesh layout of a learner state's buffer (seed axis first): transitions over
    worlds, pointers and priorities replicated (DQN's prioritized state once failed
    here before its first update)."""
    from flax import struct

    from jaxnav.distributed import make_topology, world_axes

    @struct.dataclass
    class State:
        buffer: ReplayBuffer
        step: jax.Array

    buf = ReplayBuffer.create(8, {"x": jnp.zeros((3,))}, prioritized=prioritized)
    state = jax.tree_util.tree_map(lambda x: x[None], State(buf, jnp.zeros((), jnp.int32)))
    axes = world_axes(state)
    assert axes.buffer.data == {"x": 0} and axes.buffer.ptr == -1 and axes.step == -1
    assert axes.buffer.priority == (-1 if prioritized else None)
    shardings = make_topology("all").shardings(jax.eval_shape(lambda: state))
    assert jax.tree_util.tree_structure(shardings) == jax.tree_util.tree_structure(state)


# -- targets, heads, schedules -----------------------------------------------------------


def test_dqn_targets_double_and_terminal():
    q_t = jnp.array([[1.0, 5.0, 2.0], [1.0, 5.0, 2.0]])  # the target rates a'
    q_o = jnp.array([[0.0, 0.0, 9.0], [0.0, 0.0, 9.0]])  # the online picks a' = 2
    r, disc, term = jnp.array([1.0, 1.0]), jnp.array([0.5, 0.5]), jnp.array([False, True])
    np.testing.assert_allclose(np.asarray(dqn_target(r, disc, term, q_t, None)), [3.5, 1.0])
    np.testing.assert_allclose(np.asarray(dqn_target(r, disc, term, q_t, q_o)), [2.0, 1.0])
    np.testing.assert_allclose(
        np.asarray(huber(jnp.array([0.5, -3.0]), 1.0)), [0.125, 2.5], rtol=1e-6
    )


def test_td3_target_and_smoothing():
    y = td3_target(
        jnp.array([1.0, 1.0]),
        jnp.array([0.9, 0.9]),
        jnp.array([False, True]),
        jnp.array([2.0, 2.0]),
        jnp.array([3.0, 3.0]),
    )
    np.testing.assert_allclose(np.asarray(y), [1.0 + 0.9 * 2.0, 1.0], rtol=1e-6)
    y1 = td3_target(jnp.ones(1), jnp.ones(1), jnp.zeros(1, bool), jnp.full(1, 3.0), None)
    assert float(y1[0]) == 4.0  # DDPG: the one critic
    pre = jnp.full((1000, 2), 30.0)  # pinned at +1
    a = smoothed_action(jax.random.PRNGKey(0), pre, 0.2, 0.5)
    assert float(a.max()) == 1.0 and float(a.min()) >= 0.5  # noise clipped, then the action
    np.testing.assert_array_equal(np.asarray(smoothed_action(None, pre, 0.0, 0.5)), 1.0)


def test_dueling_folds_into_one_q_head():
    enc = {"hidden": (8,), "activation": "relu"}
    net = QNetwork(5, enc, dueling=True)
    obs = jax.random.normal(jax.random.PRNGKey(1), (16, 3))
    params = net.init(jax.random.PRNGKey(0), obs)
    params = jax.tree_util.tree_map(lambda x: x + 0.3, params)  # a non-zero value head
    q = net.apply(params, obs)
    q_folded = CategoricalActor(5, enc).apply(fold_dueling(params), obs)
    np.testing.assert_allclose(np.asarray(q_folded), np.asarray(q), rtol=1e-5, atol=1e-5)
    plain = QNetwork(5, enc).init(jax.random.PRNGKey(0), obs)
    assert fold_dueling(plain) is plain


def test_schedules_and_polyak():
    f = lambda kind, t: float(linear_or_exponential(kind, 1.0, 0.01, 100, jnp.int32(t)))
    assert [f("linear", t) for t in (0, 50, 100, 500)] == pytest.approx([1.0, 0.505, 0.01, 0.01])
    assert [f("exponential", t) for t in (0, 50, 100)] == pytest.approx([1.0, 0.1, 0.01])
    new = polyak({"w": jnp.zeros(2)}, {"w": jnp.ones(2)}, 0.25)
    np.testing.assert_allclose(np.asarray(new["w"]), 0.25)
    assert float(polyak(jnp.zeros(()), jnp.ones(()), 1.0)) == 1.0  # a hard copy


D5 = ["algo=dqn", "env.actions=discrete5"]


@pytest.mark.parametrize(
    "overrides,key",
    [
        (["algo=dqn"], "env.actions"),  # DQN on continuous actions
        (["algo=td3", "env.actions=discrete5"], "env.actions"),
        (["algo=ddpg", "env.actions=discrete11"], "env.actions"),
        (
            ["algo=dqn", "env.actions=discrete5", "dqn.epsilon_schedule=cosine"],
            "dqn.epsilon_schedule",
        ),
        (["algo=dqn", "env.actions=discrete5", "dqn.epsilon_end=2"], "dqn.epsilon_end"),
        (["algo=td3", "td3.noise=pink"], "td3.noise"),
        (["algo=ddpg", "ddpg.noise_decay=1.5"], "ddpg.noise_decay"),
        (["algo=td3", "td3.policy_delay=0"], "td3.policy_delay"),
        (["algo=td3", "td3.priority_beta=2"], "td3.priority_beta"),
        ([*D5, "dqn.buffer_size=10"], "dqn.buffer_size"),
    ],
)
def test_bad_learner_values_name_the_key(overrides, key):
    with pytest.raises(ConfigError) as e:
        jaxnav.load_config(None, overrides)
    assert e.value.key == key


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_anneal_lr_falls_to_zero_over_the_learning_updates(algo):
    """Learning rates fall linearly from the configured rate to 0 over the gradient
    steps after the warm-up (a delayed actor over its own, fewer, updates)."""
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 0.0)
    over = [f"algo={algo}", f"{algo}.warmup_steps=64", f"{algo}.gradient_steps=2"]
    over += ["env.num_worlds=8", "train.total_steps=800"]
    assert make_algorithm(jaxnav.load_config(None, over), env, None).learning_rate(1e-3) == 1e-3
    learner = make_algorithm(jaxnav.load_config(None, [*over, f"{algo}.anneal_lr=true"]), env, None)
    n = (learner.num_updates - 64 // learner.steps_per_update) * 2  # gradient steps learning
    sched = learner.learning_rate(1e-3)
    assert float(sched(0)) == pytest.approx(1e-3) and float(sched(n)) == 0.0
    assert float(sched(n // 2)) == pytest.approx(5e-4)
    delayed = learner.learning_rate(1e-3, every=2)
    assert float(delayed(n // 2)) == 0.0 and float(delayed(n // 4)) == pytest.approx(5e-4)


def test_exploration_schedules_of_the_learners():
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 0.0, num_actions=3)
    cfg = jaxnav.load_config(
        None,
        [
            "algo=dqn",
            "env.actions=discrete5",
            "dqn.warmup_steps=100",
            "dqn.epsilon_schedule=exponential",
            "dqn.epsilon_end=0.01",
            "dqn.epsilon_steps=1000",
        ],
    )
    dqn = DQN(cfg, env, None)
    eps = [float(dqn.epsilon(jnp.int32(s))) for s in (0, 100, 600, 1100, 9999)]
    assert eps == pytest.approx([1.0, 1.0, 0.1, 0.01, 0.01], rel=1e-4)
    cenv = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 0.0)
    ddpg = make_algorithm(
        jaxnav.load_config(None, ["algo=ddpg", "ddpg.warmup_steps=0", "ddpg.noise_decay=0.9"]),
        cenv,
        None,
    )
    assert float(ddpg.noise_std(jnp.int32(2))) == pytest.approx(0.3 * 0.81)
    td3 = make_algorithm(jaxnav.load_config(None, ["algo=td3", "td3.warmup_steps=0"]), cenv, None)
    assert float(td3.noise_std(jnp.int32(100_000))) == pytest.approx(0.175)
    assert isinstance(ddpg, TD3) and ddpg.critics == ("q1",) and td3.critics == ("q1", "q2")


# -- probes ----------------------------------------------------------------------------

PROBE = [
    "env.num_worlds=8",
    "network.hidden=[32,32]",
    "train.updates_per_chunk=100",
]


def _probe_overrides(algo, extra):
    common = [
        "batch_size=64",
        "warmup_steps=64",
        "gradient_steps=2",
        "buffer_size=4096",
        "learning_rate=3e-3",
    ]
    return [*PROBE, f"algo={algo}", *[f"{algo}.{c}" for c in common], *extra]


def _train_probe(algo, env, extra=(), chunks=5):
    cfg = jaxnav.load_config(None, _probe_overrides(algo, extra))
    learner = make_algorithm(cfg, env, None)
    state = learner.init(jax.random.PRNGKey(0))
    chunk = jax.jit(learner.chunk)
    for _ in range(chunks):
        state, metrics = chunk(state)
    assert np.isfinite(np.asarray(metrics["loss"])).all()
    assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree_util.tree_leaves(state.params))
    return learner, state


def _q_discrete(dqn, state, obs):
    actor, stats = dqn.policy_params(state)
    return np.asarray(dqn.policy_net.apply(actor, dqn.normalize(stats, obs)))


DISCRETE = ["env.actions=discrete5", "dqn.epsilon_steps=2000"]


def test_dqn_probe_bandit_double_dueling_prioritized():
    # one step: the right action (0 for +1, 2 for -1) pays 1, the others 0
    obs_fn = lambda k: jnp.where(jax.random.bernoulli(k), 1.0, -1.0)[None]
    reward = lambda o, a: jnp.where(a == jnp.where(o[0] > 0, 0, 2), 1.0, 0.0)
    env = ProbeEnv(obs_fn, reward, num_actions=3)
    extra = [*DISCRETE, "dqn.double=true", "dqn.dueling=true", "dqn.prioritized=true"]
    dqn, state = _train_probe("dqn", env, extra)
    for s, best in ((1.0, 0), (-1.0, 2)):
        obs = jnp.array([s])
        actor, stats = dqn.policy_params(state)
        assert int(dqn.act(actor, stats, obs)) == best
        assert _q_discrete(dqn, state, obs)[best] == pytest.approx(1.0, abs=0.1)  # Q = r


@pytest.mark.parametrize("truncate", [True, False], ids=["timeout", "terminal"])
def test_dqn_probe_timeout_bootstraps_hard_target_nstep(truncate):
    # reward 1 every step, episodes of one step: a timeout bootstraps, Q = 1 / (1 - gamma)
    # = 2; a termination does not, Q = 1
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 1.0, truncate=truncate, num_actions=3)
    extra = [
        *DISCRETE,
        "dqn.gamma=0.5",
        "dqn.double=false",
        "dqn.dueling=false",
        "dqn.n_step=2",
        "dqn.tau=1.0",
        "dqn.target_update_every=20",
    ]
    dqn, state = _train_probe("dqn", env, extra)
    q = _q_discrete(dqn, state, jnp.ones(1))
    np.testing.assert_allclose(q, 2.0 if truncate else 1.0, atol=0.1)


class TwoRobotBandit(ProbeEnv):
    """Two robots per world seeing +1 and -1: the right action (0 for +1, 2 for -1)
    pays 1. One parameter-shared Q-network must learn both."""

    num_agents = 2

    def __init__(self):
        super().__init__(None, None, num_actions=3)

    def reset(self, key, params):
        obs = jnp.array([[1.0], [-1.0]])
        return obs, (jnp.zeros((), jnp.int32), obs)

    def step(self, key, state, action, params):
        _, obs = state
        best = jnp.where(obs[:, 0] > 0, 0, 2)
        reward = jnp.where(action == best, 1.0, 0.0)
        done = jnp.ones((2,), bool)
        info = {
            "active": done,
            "final_obs": obs,
            "reward_terms": {name: jnp.zeros((2,)) for name in TERMS},
            "episode": {
                "done": jnp.bool_(True),
                "return": reward,
                "success": ~done,
                "collision": ~done,
                "timeout": ~done,
                "length": jnp.ones((2,), jnp.int32),
            },
        }
        return obs, state, reward, done, ~done, info


def test_dqn_shares_one_network_over_robots():
    dqn, state = _train_probe("dqn", TwoRobotBandit(), [*DISCRETE, "dqn.buffer_size=8192"], 3)
    assert int(state.buffer.size) == 300 * 8 * 2  # one transition per robot and step
    actor, stats = dqn.policy_params(state)
    np.testing.assert_array_equal(np.asarray(dqn.act(actor, stats, state.obs[0])), [0, 2])


BANDIT = dict(
    obs_fn=lambda k: jnp.where(jax.random.bernoulli(k), 1.0, -1.0)[None],
    reward_fn=lambda o, a: 1.0 - (a[0] - 0.5 * o[0]) ** 2 - a[1] ** 2,
)


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_continuous_probe_bandit_q_value(algo):
    learner, state = _train_probe(algo, ProbeEnv(**BANDIT), [f"{algo}.noise_scale=0.5"])
    actor, stats = learner.policy_params(state)
    for s in (1.0, -1.0):
        a = learner.act(actor, stats, jnp.array([s]))
        assert float(a[0]) == pytest.approx(0.5 * s, abs=0.15) and abs(float(a[1])) < 0.15
        obs_n = learner.normalize(stats, jnp.array([s]))
        q = learner.critic.apply(state.params["q1"], obs_n, a)
        assert float(q) == pytest.approx(1.0, abs=0.15)  # one step: Q = r


def test_td3_probe_timeout_bootstraps():
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 1.0, truncate=True)
    learner, state = _train_probe("td3", env, ["td3.gamma=0.5", "td3.n_step=2", "td3.tau=0.05"])
    actor, stats = learner.policy_params(state)
    obs_n = learner.normalize(stats, jnp.ones(1))
    for a in ([0.0, 0.0], [0.8, -0.8]):
        q = learner.critic.apply(state.params["q1"], obs_n, jnp.array(a))
        assert float(q) == pytest.approx(2.0, abs=0.15)  # 1 + 0.5 * 2


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_continuous_probe_actions_pinned_at_the_bound_stay_finite(algo):
    # reward grows with a0 without limit: tanh is pushed to +1 for many updates
    env = ProbeEnv(lambda k: jnp.ones(1), lambda o, a: 10.0 * a[0], length=3, truncate=True)
    extra = [f"{algo}.noise=ou", f"{algo}.prioritized=true"] if algo == "ddpg" else []
    learner, state = _train_probe(algo, env, extra, chunks=8)
    actor, stats = learner.policy_params(state)
    assert float(learner.act(actor, stats, jnp.ones(1))[0]) > 0.95
