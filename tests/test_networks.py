"""The networks' parameter trees carry explicit layer names (exports depend on them)."""

import jax
import jax.numpy as jnp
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
