"""Checkpoints written before the networks named their layers still restore."""

import jax
import jax.numpy as jnp
import numpy as np
from flax import traverse_util

from jaxnav.checkpoint import CheckpointDir, legacy_path
from jaxnav.networks import Critic, GaussianActor, QCritic, TanhGaussianActor

ENC = {"hidden": (4, 4), "activation": "tanh", "lidar": None, "conv_channels": (), "conv_kernel": 3}


def _old_name(path: str) -> str:
    """What flax's automatic naming called a path (the layout of the old networks:
    Encoder_0/Dense_i, then the heads Dense_0, Dense_1 in definition order)."""
    heads = {"mean": "Dense_0", "raw_log_std": "Dense_1", "value": "Dense_0", "q": "Dense_0"}
    parts = []
    for part in path.split("/"):
        if part == "encoder":
            part = "Encoder_0"
        elif part.startswith("hidden_"):
            part = "Dense_" + part[len("hidden_") :]
        part = heads.get(part, part)
        parts.append(part)
    return "/".join(parts)


def _state():
    obs, act = jnp.zeros((1, 6)), jnp.zeros((1, 2))
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    return {
        "params": {
            "actor": GaussianActor(2, ENC, -0.5).init(keys[0], obs),
            "critic": Critic(ENC).init(keys[1], obs),
            "sac_actor": TanhGaussianActor(2, ENC).init(keys[2], obs),
            "q1": QCritic(ENC).init(keys[3], obs, act),
        },
        "update": jnp.int32(7),
    }


def test_legacy_paths_map_onto_the_named_layers():
    flat = traverse_util.flatten_dict(_state(), sep="/")
    names = set(flat)
    assert "params/sac_actor/params/raw_log_std/kernel" in names
    for name in names:
        assert legacy_path(_old_name(name), names) == name


def test_a_checkpoint_with_automatic_names_restores(tmp_path):
    state = _state()
    flat = traverse_util.flatten_dict(state, sep="/")
    old = traverse_util.unflatten_dict({_old_name(k): v for k, v in flat.items()}, sep="/")
    ck = CheckpointDir(tmp_path, keep=1)
    ck.save(64, old, {"updates": 1})
    restored, meta = ck.restore(64, jax.tree_util.tree_map(jnp.zeros_like, state))
    for a, b in zip(jax.tree_util.tree_leaves(state), jax.tree_util.tree_leaves(restored)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert meta["updates"] == 1
