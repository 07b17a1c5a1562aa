"""Permutation-invariant encoders of the observation's neighbour slots
(``network.neighbors``: ``deepsets`` or ``attention``; ``flat`` feeds the slots to the
MLP as plain inputs and never reaches this module).

The neighbour block is the observation's last part (see :mod:`jaxnav.sim.observation`):
K slots of ``NEIGHBOR_FEATURES`` = 6 values ``(x, y, vx, vy, radius, flag)`` in the
robot frame (m, m/s, m), ``flag`` 1 for a real disc (2 for a pedestrian with
``env.observation.neighbor_kind``) and 0 for padding (fewer than K other discs present;
the slot is all zeros then). A slot is valid where ``flag > 0.5``; the flag is also an
input feature, which is how the kind reaches the encoder. A set encoder reads K from
the input size, so a policy trained with K slots runs with any other K (the weights act
per slot).

* ``deepsets``: ``phi`` (an MLP, layers ``phi_{i}``) on every slot, then the sum, mean
  or max over the valid slots (0 when there is none).
* ``attention`` (SARL, Chen et al. 2019): ``e_i = phi(n_i)``; a score
  ``s_i = score_out(act(score_0([e_i, mean_j e_j])))`` with the mean over valid slots;
  ``softmax`` of the scores over valid slots; the output ``sum_i w_i e_i`` (0 when no
  slot is valid).

The set encoders see the neighbour block un-normalized (its features are metric and the
flag must keep its values 0/1/2): :func:`raw_neighbors` makes the observation
normalizer the identity there (still clipped to ``[-CLIP, CLIP]``), which also makes the
exported normalizer K-agnostic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from jaxnav.networks.normalizer import RunningStats
from jaxnav.sim.observation import NEIGHBOR_FEATURES

VALID = NEIGHBOR_FEATURES - 1  # index of the flag (valid > 0.5; 2 a pedestrian) in a slot
_NEG = -1e9  # a masked score or max-pool entry (finite: no inf/nan in the gradients)


def split_neighbors(x: jax.Array, start: int, tail: int) -> tuple[jax.Array, jax.Array]:
    """(rest (..., D - 6K), slots (..., K, 6)) of inputs (..., D) whose neighbour block
    starts at ``start`` and is followed by ``tail`` more values (a Q-critic's action);
    K is what the size leaves."""
    stop = x.shape[-1] - tail
    if (stop - start) % NEIGHBOR_FEATURES or stop < start:
        raise ValueError(
            f"{stop - start} neighbour values are not whole slots of {NEIGHBOR_FEATURES}"
        )
    slots = x[..., start:stop].reshape(*x.shape[:-1], -1, NEIGHBOR_FEATURES)
    return jnp.concatenate([x[..., :start], x[..., stop:]], axis=-1), slots


def raw_neighbors(stats: RunningStats, block: tuple[int, int]) -> RunningStats:
    """``stats`` with the neighbour block ``[start, stop)`` normalized as the identity
    (mean 0, variance 1)."""
    start, stop = block
    # jnp.asarray: export hands in host (NumPy) statistics restored from a checkpoint
    mean, var = jnp.asarray(stats.mean), jnp.asarray(stats.var)
    return stats.replace(mean=mean.at[start:stop].set(0.0), var=var.at[start:stop].set(1.0))


class NeighborEncoder(nn.Module):
    """Neighbour slots (..., K, 6) -> one feature vector (..., neighbor_hidden[-1])."""

    kind: str  # deepsets | attention
    hidden: Sequence[int]
    activation: str = "tanh"
    pool: str = "mean"  # deepsets: sum | mean | max

    @nn.compact
    def __call__(self, slots: jax.Array) -> jax.Array:
        from jaxnav.networks.mlp import ACTIVATIONS, orthogonal

        act = ACTIVATIONS[self.activation]
        valid = slots[..., VALID] > 0.5  # (..., K)
        m = valid[..., None].astype(slots.dtype)  # (..., K, 1)
        e = slots
        for i, width in enumerate(self.hidden):
            e = act(nn.Dense(width, kernel_init=orthogonal(math.sqrt(2)), name=f"phi_{i}")(e))
        total = jnp.sum(e * m, axis=-2)  # (..., H)
        count = jnp.maximum(jnp.sum(m, axis=-2), 1.0)  # (..., 1)
        if self.kind == "deepsets":
            if self.pool == "sum":
                return total
            if self.pool == "mean":
                return total / count
            best = jnp.max(jnp.where(valid[..., None], e, _NEG), axis=-2)
            return jnp.where(jnp.any(valid, axis=-1)[..., None], best, 0.0)
        if self.kind != "attention":
            raise ValueError(f"unknown neighbour encoder {self.kind!r}")
        mean = jnp.broadcast_to((total / count)[..., None, :], e.shape)
        z = jnp.concatenate([e, mean], axis=-1)
        z = act(nn.Dense(e.shape[-1], kernel_init=orthogonal(math.sqrt(2)), name="score_0")(z))
        s = nn.Dense(1, kernel_init=orthogonal(1.0), name="score_out")(z)[..., 0]  # (..., K)
        s = jnp.where(valid, s, _NEG)
        ex = jnp.exp(s - jnp.max(s, axis=-1, keepdims=True)) * m[..., 0]
        w = ex / jnp.maximum(jnp.sum(ex, axis=-1, keepdims=True), 1e-12)
        return jnp.sum(w[..., None] * e, axis=-2)


def neighbor_kwargs(net_cfg, layout) -> dict:
    """The Encoder settings of ``network.neighbors`` ({} for flat)."""
    if net_cfg.neighbors == "flat":
        return {}
    return {
        "neighbors": net_cfg.neighbors,
        "neighbor_block": (layout.slices["neighbors"][0], 0),
        "neighbor_hidden": tuple(net_cfg.neighbor_hidden),
        "neighbor_pool": net_cfg.neighbor_pool,
    }


__all__ = ["NeighborEncoder", "neighbor_kwargs", "raw_neighbors", "split_neighbors"]
