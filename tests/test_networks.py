"""The networks' parameter trees carry explicit layer names (exports depend on them)."""

import jax
import jax.extend.core
import jax.numpy as jnp
import numpy as np
from flax import traverse_util

from jaxnav.networks import CategoricalActor, Critic, GaussianActor, QCritic, TanhGaussianActor

ENC = {"hidden": (8, 6), "lidar": (0, 2, 4), "conv_channels": (3, 5), "conv_kernel": 3}
OBS = jnp.zeros((1, 11))  # 2 frames x 4 beams of lidar, then 3 other values
ENCODER = {
    f"encoder/{layer}/{p}"
    for layer in ("conv_0", "conv_1", "hidden_0", "hidden_1")
    for p in ("kernel", "bias")
}


def _names(net, *args) -> set[str]:
    params = net.init(jax.random.PRNGKey(0), *args)["params"]
    return set(traverse_util.flatten_dict(params, sep="/"))


def test_parameter_names_are_explicit():
    assert _names(GaussianActor(2, ENC), OBS) == ENCODER | {
        "mean/kernel",
        "mean/bias",
        "log_std",  # PPO reads params["actor"]["params"]["log_std"]
    }
    assert _names(CategoricalActor(5, ENC), OBS) == ENCODER | {"logits/kernel", "logits/bias"}
    assert _names(TanhGaussianActor(2, ENC), OBS) == ENCODER | {
        "mean/kernel",
        "mean/bias",
        "raw_log_std/kernel",
        "raw_log_std/bias",
    }
    assert _names(Critic(ENC), OBS) == ENCODER | {"value/kernel", "value/bias"}
    assert _names(QCritic(ENC), OBS[:, :9], jnp.zeros((1, 2))) == ENCODER | {
        "q/kernel",
        "q/bias",
    }


def _qr_operand_ranks(jaxpr) -> list[int]:
    """Ranks of every QR factorization's operand in ``jaxpr``, sub-jaxprs included."""
    ranks = []
    for eqn in jaxpr.eqns:
        if "geqrf" in eqn.primitive.name or eqn.primitive.name == "qr":
            ranks.append(eqn.invars[0].aval.ndim)
        for sub in jax.extend.core.jaxprs_in_params(eqn.params):
            ranks += _qr_operand_ranks(sub)
    return ranks


def test_seeds_initialize_without_batched_qr():
    """Several seeds' networks initialize one seed at a time, each as a plain init would:
    a vmapped orthogonal initializer is a batched QR, which deadlocks jaxlib 0.10's CPU
    thread pool (3 seeds of SAC on 2 cores hung for good)."""
    from jaxnav.algorithms.base import init_over_seeds

    def init(key):
        return Critic(ENC).init(key, OBS)["params"]

    keys = jax.random.split(jax.random.PRNGKey(3), 3)
    ranks = _qr_operand_ranks(jax.make_jaxpr(lambda k: init_over_seeds(init, k))(keys).jaxpr)
    assert ranks and all(r == 2 for r in ranks)  # one matrix per QR: never a batch
    stacked = jax.jit(lambda k: init_over_seeds(init, k))(keys)
    for i in range(3):
        one = init(keys[i])
        jax.tree_util.tree_map(
            lambda a, b, i=i: np.testing.assert_array_equal(a[i], b), stacked, one
        )
