"""Actor and critic networks (separate weights), orthogonal initialization.

Both run an encoder over the observation: an MLP, optionally preceded by circular 1D
convolutions over the lidar part (the scan wraps around for a 360-degree lidar, so the
convolution pads circularly instead of with zeros) and by a permutation-invariant
encoder of the neighbour slots (:mod:`jaxnav.networks.neighbors`), whose output is
appended to the MLP's input.

Every layer is named explicitly, so the parameter tree (and the exported
``policy.npz``, see :mod:`jaxnav.export`) does not shift when a layer is added:

* ``encoder/conv_{i}`` (conv encoder only), ``encoder/neighbors/phi_{i}`` (and
  ``score_0``, ``score_out`` for attention; set encoders only), ``encoder/hidden_{i}``;
* heads: ``mean`` and ``log_std`` (a parameter, :class:`GaussianActor`) or ``raw_log_std``
  (a layer, :class:`TanhGaussianActor`), ``logits``, ``value``, ``q``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from jaxnav.networks.neighbors import NeighborEncoder, neighbor_kwargs, split_neighbors

ACTIVATIONS = {"tanh": nn.tanh, "relu": nn.relu, "elu": nn.elu, "silu": nn.silu}


def orthogonal(scale: float):
    return nn.initializers.orthogonal(scale)


class Encoder(nn.Module):
    """Observation (..., D) -> features (..., hidden[-1])."""

    hidden: Sequence[int]
    activation: str = "tanh"
    lidar: tuple[int, int, int] | None = None  # (start, frames, beams) for the conv encoder
    conv_channels: Sequence[int] = ()
    conv_kernel: int = 5
    neighbors: str = "flat"  # flat | deepsets | attention
    # set encoders: (start, tail) of the neighbour block, ``tail`` values after it
    neighbor_block: tuple[int, int] | None = None
    neighbor_hidden: Sequence[int] = ()
    neighbor_pool: str = "mean"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        pooled = None
        if self.neighbors != "flat":  # the block comes after the lidar: its slice holds
            x, slots = split_neighbors(x, *self.neighbor_block)
            pooled = NeighborEncoder(
                self.neighbors,
                self.neighbor_hidden,
                self.activation,
                self.neighbor_pool,
                name="neighbors",
            )(slots)
        if self.lidar is not None and self.conv_channels:
            start, frames, beams = self.lidar
            stop = start + frames * beams
            scan = x[..., start:stop].reshape(*x.shape[:-1], frames, beams)
            h = jnp.swapaxes(scan, -1, -2)  # (..., beams, frames): frames are channels
            pad = self.conv_kernel // 2
            for i, c in enumerate(self.conv_channels):
                h = jnp.concatenate([h[..., beams - pad :, :], h, h[..., :pad, :]], axis=-2)
                h = act(
                    nn.Conv(
                        c,
                        (self.conv_kernel,),
                        padding="VALID",
                        kernel_init=orthogonal(math.sqrt(2)),
                        name=f"conv_{i}",
                    )(h)
                )
            h = h.reshape(*x.shape[:-1], -1)
            x = jnp.concatenate([h, x[..., :start], x[..., stop:]], axis=-1)
        if pooled is not None:
            x = jnp.concatenate([x, pooled], axis=-1)
        for i, width in enumerate(self.hidden):
            x = act(nn.Dense(width, kernel_init=orthogonal(math.sqrt(2)), name=f"hidden_{i}")(x))
        return x


class GaussianActor(nn.Module):
    """Mean (..., A) and a state-independent log-std (A,)."""

    action_dim: int
    encoder: dict
    init_log_std: float = -0.5

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        h = Encoder(**self.encoder, name="encoder")(obs)
        mean = nn.Dense(self.action_dim, kernel_init=orthogonal(0.01), name="mean")(h)
        log_std = self.param(
            "log_std", nn.initializers.constant(self.init_log_std), (self.action_dim,)
        )
        return mean, log_std


class CategoricalActor(nn.Module):
    """Logits (..., K)."""

    num_actions: int
    encoder: dict

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        h = Encoder(**self.encoder, name="encoder")(obs)
        return nn.Dense(self.num_actions, kernel_init=orthogonal(0.01), name="logits")(h)


class Critic(nn.Module):
    """State value (...,)."""

    encoder: dict

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        h = Encoder(**self.encoder, name="encoder")(obs)
        return nn.Dense(1, kernel_init=orthogonal(1.0), name="value")(h)[..., 0]


def encoder_kwargs(net_cfg, layout) -> dict:
    """Encoder settings from a NetworkConfig and the env's ObsLayout."""
    lidar = None
    if net_cfg.lidar_encoder == "conv":
        lidar = (layout.slices["lidar"][0], layout.frame_stack, layout.num_beams)
    return {
        "hidden": tuple(net_cfg.hidden),
        "activation": net_cfg.activation,
        "lidar": lidar,
        "conv_channels": tuple(net_cfg.conv_channels) if lidar else (),
        "conv_kernel": net_cfg.conv_kernel,
        **neighbor_kwargs(net_cfg, layout),
    }


class TanhGaussianActor(nn.Module):
    """Mean (..., A) and a state-dependent raw log-std (..., A) of the pre-tanh Gaussian
    (clamp it with ``jaxnav.algorithms.sac.losses.clamp_log_std``)."""

    action_dim: int
    encoder: dict

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        h = Encoder(**self.encoder, name="encoder")(obs)
        mean = nn.Dense(self.action_dim, kernel_init=orthogonal(0.01), name="mean")(h)
        raw_log_std = nn.Dense(self.action_dim, kernel_init=orthogonal(0.01), name="raw_log_std")(h)
        return mean, raw_log_std


class QCritic(nn.Module):
    """Q(s, a) (...,): the action is appended to the encoded observation's input."""

    encoder: dict

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        # the action goes last, so the lidar slice of a conv encoder is unchanged (and
        # the neighbour block of a set encoder is followed by it)
        enc = self.encoder
        if enc.get("neighbor_block") is not None:
            start, tail = enc["neighbor_block"]
            enc = {**enc, "neighbor_block": (start, tail + action.shape[-1])}
        h = Encoder(**enc, name="encoder")(jnp.concatenate([obs, action], axis=-1))
        return nn.Dense(1, kernel_init=orthogonal(1.0), name="q")(h)[..., 0]


class DeterministicActor(nn.Module):
    """The pre-tanh action (..., A) of a deterministic policy (TD3, DDPG): the action is
    ``tanh`` of it (the ``deterministic_tanh`` head of an exported policy)."""

    action_dim: int
    encoder: dict

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        h = Encoder(**self.encoder, name="encoder")(obs)
        return nn.Dense(self.action_dim, kernel_init=orthogonal(0.01), name="mean")(h)


class QNetwork(nn.Module):
    """Q-values (..., K) of K discrete actions. Plain: one ``logits`` layer gives Q.
    Dueling: ``value`` V(s) (1 unit) and ``logits`` advantages A(s, k), combined as
    Q = V + A - mean_k A (see :func:`fold_dueling` for the single-layer equivalent)."""

    num_actions: int
    encoder: dict
    dueling: bool = False

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        h = Encoder(**self.encoder, name="encoder")(obs)
        adv = nn.Dense(self.num_actions, kernel_init=orthogonal(1.0), name="logits")(h)
        if not self.dueling:
            return adv
        v = nn.Dense(1, kernel_init=orthogonal(1.0), name="value")(h)
        return v + adv - jnp.mean(adv, axis=-1, keepdims=True)


def fold_dueling(params: dict) -> dict:
    """The parameters of a plain Q head equal to a dueling one: Q = V + A - mean A is
    linear in the last features, so ``logits`` becomes W_A - mean_k W_A + w_V (and the
    same for the bias) and ``value`` goes away. The result runs in
    :class:`CategoricalActor` (and in every exported ``categorical`` policy) and gives
    the same Q-values. Plain (non-dueling) parameters are returned as they are."""
    p = dict(params["params"])
    if "value" not in p:
        return params
    v, a = p.pop("value"), p["logits"]
    p["logits"] = {
        "kernel": a["kernel"] - jnp.mean(a["kernel"], axis=-1, keepdims=True) + v["kernel"],
        "bias": a["bias"] - jnp.mean(a["bias"], axis=-1, keepdims=True) + v["bias"],
    }
    return {"params": p}
