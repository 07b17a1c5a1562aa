"""PPO's pure pieces: generalized advantage estimation and the clipped losses."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminated: jax.Array,
    boundary: jax.Array,
    gamma: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """Generalized advantage estimation by a reverse scan over time.

    Args:
        rewards, values: (T, ...) reward of and value before each step.
        next_values: (T, ...) value of the true next observation of each step (the
            pre-reset ``final_obs`` where an episode ended), so truncated episodes
            bootstrap from where they stopped.
        terminated: (T, ...) the episode ended in a terminal state: no bootstrap.
        boundary: (T, ...) the episode ended (terminated or truncated): the advantage
            recursion does not cross it.

    Returns:
        advantages (T, ...) and value targets (T, ...).
    """
    not_term = 1.0 - terminated.astype(jnp.float32)
    cont = 1.0 - boundary.astype(jnp.float32)
    deltas = rewards + gamma * not_term * next_values - values

    def body(acc, x):
        delta, c = x
        acc = delta + gamma * lam * c * acc
        return acc, acc

    _, adv = jax.lax.scan(body, jnp.zeros_like(deltas[0]), (deltas, cont), reverse=True)
    return adv, adv + values


def masked_mean(x: jax.Array, mask: jax.Array) -> jax.Array:
    m = mask.astype(jnp.float32)
    return jnp.sum(x * m) / jnp.maximum(jnp.sum(m), 1.0)


def ppo_losses(
    logp: jax.Array,
    old_logp: jax.Array,
    advantages: jax.Array,
    values: jax.Array,
    old_values: jax.Array,
    targets: jax.Array,
    entropy: jax.Array,
    mask: jax.Array,
    clip_eps: float,
    clip_value: bool,
    normalize_advantages: bool = True,
) -> dict[str, jax.Array]:
    """Clipped-surrogate policy loss, (optionally clipped) value loss, entropy, KL.

    All inputs are (B,) over a minibatch; ``mask`` selects the transitions that count
    (agents that were running). Advantages are normalized within the minibatch.
    """
    if normalize_advantages:
        mu = masked_mean(advantages, mask)
        std = jnp.sqrt(masked_mean((advantages - mu) ** 2, mask))
        advantages = (advantages - mu) / (std + 1e-8)
    log_ratio = logp - old_logp
    ratio = jnp.exp(log_ratio)
    surrogate = jnp.minimum(
        ratio * advantages, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * advantages
    )
    policy = -masked_mean(surrogate, mask)
    v_err = (values - targets) ** 2
    if clip_value:
        v_clipped = old_values + jnp.clip(values - old_values, -clip_eps, clip_eps)
        v_err = jnp.maximum(v_err, (v_clipped - targets) ** 2)
    return {
        "policy_loss": policy,
        "value_loss": 0.5 * masked_mean(v_err, mask),
        "entropy": masked_mean(entropy, mask),
        "approx_kl": masked_mean((ratio - 1.0) - log_ratio, mask),
        "clip_fraction": masked_mean((jnp.abs(ratio - 1.0) > clip_eps).astype(jnp.float32), mask),
    }
