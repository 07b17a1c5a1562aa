"""SAC's pure pieces: the tanh-squashed Gaussian, the critic target, the temperature."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def clamp_log_std(raw: jax.Array) -> jax.Array:
    """Smoothly map an unbounded output into [LOG_STD_MIN, LOG_STD_MAX]."""
    return LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (jnp.tanh(raw) + 1.0)


def squashed_sample(key: jax.Array, mean: jax.Array, log_std: jax.Array):
    """Sample a = tanh(u), u ~ N(mean, std); returns (a, log pi(a)) summed over the last axis.

    The change of variables subtracts log(1 - tanh(u)^2), computed stably as
    2 * (log 2 - u - softplus(-2u)), which stays finite when |u| is large (actions
    pinned at the bounds).
    """
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    return jnp.tanh(u), squashed_log_prob(u, mean, log_std)


def squashed_log_prob(u: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """log pi(tanh(u)) for pre-squash samples u."""
    z = (u - mean) * jnp.exp(-log_std)
    gauss = jnp.sum(-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi), axis=-1)
    log_det = jnp.sum(2.0 * (math.log(2.0) - u - jax.nn.softplus(-2.0 * u)), axis=-1)
    return gauss - log_det


def critic_target(
    reward: jax.Array,
    discount: jax.Array,
    terminated: jax.Array,
    next_q1: jax.Array,
    next_q2: jax.Array,
    next_logp: jax.Array,
    alpha: jax.Array,
) -> jax.Array:
    """y = r + discount * (1 - terminated) * (min(Q1', Q2') - alpha * log pi(a'|s')).

    ``discount`` is gamma**n for an n-step transition whose reward is already the
    discounted n-step sum. Timeouts are not terminal: they bootstrap.
    """
    soft_v = jnp.minimum(next_q1, next_q2) - alpha * next_logp
    return reward + discount * (1.0 - terminated.astype(jnp.float32)) * soft_v


def alpha_loss(
    log_alpha: jax.Array, logp: jax.Array, target_entropy: float, mask: jax.Array
) -> jax.Array:
    """Temperature loss: its gradient raises alpha when the entropy (-logp) is below the
    target and lowers it when above."""
    m = mask.astype(jnp.float32)
    return -jnp.sum(log_alpha * jax.lax.stop_gradient(logp + target_entropy) * m) / jnp.maximum(
        jnp.sum(m), 1.0
    )


def piecewise_alpha(step: jax.Array, boundaries: tuple[int, ...], values: tuple[float, ...]):
    """values[i] while step < boundaries[i]; values[-1] after the last boundary."""
    idx = jnp.sum(step >= jnp.asarray(boundaries, jnp.int32)) if boundaries else 0
    return jnp.asarray(values, jnp.float32)[idx]
