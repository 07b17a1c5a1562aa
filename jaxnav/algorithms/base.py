"""What every learner shares: the chunked and whole-run loops, and per-step statistics."""

from __future__ import annotations

import jax
import jax.numpy as jnp


class Learner:
    """Subclasses define ``init(key)``, ``update(state) -> (state, metrics)``, ``cfg`` and
    ``num_updates``."""

    def chunk(self, state):
        """``train.updates_per_chunk`` updates in one jittable call; metrics stacked."""
        return jax.lax.scan(
            lambda s, _: self.update(s), state, None, length=self.cfg.train.updates_per_chunk
        )

    def train(self, key: jax.Array):
        """The whole run as one jittable function (``jax.vmap`` it over seeds)."""
        state = self.init(key)
        return jax.lax.scan(lambda s, _: self.update(s), state, None, length=self.num_updates)


def step_stats(info: dict, reward: jax.Array) -> dict:
    """Sums over one vectorized step (W worlds, N agents) that the host loop turns into
    episode means: finished episodes (per agent, counted when their world ends), their
    return/success/collision/timeout/length sums, active agent-steps, and every weighted
    reward term as ``reward/<name>`` summed over active agent-steps."""
    ep, active = info["episode"], info["active"]
    done = jnp.broadcast_to(ep["done"][:, None], reward.shape).astype(jnp.float32)
    return {
        "episodes": jnp.sum(done),
        "return_sum": jnp.sum(done * ep["return"]),
        "success_sum": jnp.sum(done * ep["success"]),
        "collision_sum": jnp.sum(done * ep["collision"]),
        "timeout_sum": jnp.sum(done * ep["timeout"]),
        "length_sum": jnp.sum(done * ep["length"]),
        "active_steps": jnp.sum(active),
        **{
            f"reward/{name}": jnp.sum(jnp.where(active, term, 0.0))
            for name, term in info["reward_terms"].items()
        },
    }
