"""Running mean/variance (parallel Welford update), kept in the training state so that
checkpoints and exported policies carry the observation normalization."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

CLIP = 10.0  # normalized observations are clipped to [-CLIP, CLIP]


@struct.dataclass
class RunningStats:
    mean: jax.Array  # (D,) or ()
    var: jax.Array
    count: jax.Array  # ()

    @classmethod
    def create(cls, shape: tuple[int, ...] = ()) -> RunningStats:
        return cls(jnp.zeros(shape), jnp.ones(shape), jnp.asarray(1e-4, jnp.float32))

    def update(self, x: jax.Array, mask: jax.Array | None = None) -> RunningStats:
        """Fold in samples x (..., *shape); ``mask`` (...) selects the ones that count."""
        # sums over the sample axes as they are (no flattening: a batch sharded over
        # devices by worlds reduces in place, with one all-reduce of the sums)
        lead = x.shape[: x.ndim - self.mean.ndim]
        axes = tuple(range(len(lead)))
        w = jnp.ones(lead) if mask is None else mask.reshape(lead).astype(jnp.float32)
        n = jnp.sum(w)
        wb = w.reshape(*lead, *([1] * self.mean.ndim))
        b_mean = jnp.sum(wb * x, axis=axes) / jnp.maximum(n, 1.0)
        b_var = jnp.sum(wb * (x - b_mean) ** 2, axis=axes) / jnp.maximum(n, 1.0)
        tot = self.count + n
        delta = b_mean - self.mean
        mean = self.mean + delta * n / tot
        m2 = self.var * self.count + b_var * n + delta**2 * self.count * n / tot
        new = RunningStats(mean, m2 / tot, tot)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(n > 0, a, b), new, self)

    def normalize(self, x: jax.Array) -> jax.Array:
        return jnp.clip((x - self.mean) / jnp.sqrt(self.var + 1e-8), -CLIP, CLIP)
