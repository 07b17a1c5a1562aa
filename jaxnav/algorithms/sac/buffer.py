"""A replay buffer of static capacity living inside the training state.

A transition is any pytree of arrays (a NamedTuple, a dataclass, a dict); the buffer
holds the same pytree with a leading capacity axis on every leaf. Transitions are
written at ``(ptr + i) % capacity`` with ``.at[].set`` (in place when the state buffer
is donated to the jitted update) and sampled uniformly from the filled slots.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayBuffer:
    data: Any  # the transition pytree, every leaf (capacity, ...)
    ptr: jax.Array  # () int32 next write position
    size: jax.Array  # () int32 filled slots

    @classmethod
    def create(cls, capacity: int, example: Any) -> ReplayBuffer:
        """Empty buffer whose slots have the shapes/dtypes of one ``example`` transition."""
        data = jax.tree_util.tree_map(
            lambda x: jnp.zeros((capacity, *jnp.shape(x)), jnp.asarray(x).dtype), example
        )
        return cls(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))

    @property
    def capacity(self) -> int:
        return jax.tree_util.tree_leaves(self.data)[0].shape[0]

    def add(self, batch: Any) -> ReplayBuffer:
        """Append a batch of transitions (leading axis B <= capacity), wrapping around."""
        n = jax.tree_util.tree_leaves(batch)[0].shape[0]
        cap = self.capacity
        idx = (self.ptr + jnp.arange(n)) % cap
        data = jax.tree_util.tree_map(lambda d, x: d.at[idx].set(x), self.data, batch)
        return ReplayBuffer(data, (self.ptr + n) % cap, jnp.minimum(self.size + n, cap))

    def sample(self, key: jax.Array, batch_size: int) -> Any:
        """``batch_size`` transitions drawn uniformly (with replacement) from filled slots."""
        idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(self.size, 1))
        return jax.tree_util.tree_map(lambda d: d[idx], self.data)
