"""Log-probabilities and entropies written out (no distribution library)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from jaxnav.deploy.policy import HEAD_RULES as POLICY_HEADS  # network.policy -> rule

_LOG_2PI = math.log(2 * math.pi)


def gaussian_log_prob(x: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Diagonal Gaussian log-density, summed over the last axis."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * _LOG_2PI, axis=-1)


def gaussian_entropy(log_std: jax.Array) -> jax.Array:
    return jnp.sum(log_std + 0.5 * (1.0 + _LOG_2PI), axis=-1)


def categorical_log_prob(a: jax.Array, logits: jax.Array) -> jax.Array:
    logp = jax.nn.log_softmax(logits)
    return jnp.take_along_axis(logp, a[..., None].astype(jnp.int32), axis=-1)[..., 0]


def categorical_entropy(logits: jax.Array) -> jax.Array:
    logp = jax.nn.log_softmax(logits)
    return -jnp.sum(jnp.exp(logp) * logp, axis=-1)


def unit_disc(a: jax.Array) -> jax.Array:
    """(..., 2) vectors scaled down into the unit disc, direction kept (``ppo.action_bound
    = disc``: how a sample or the ``gaussian_disc`` mean becomes a holonomic command)."""
    n = jnp.sqrt(jnp.sum(a * a, axis=-1, keepdims=True))
    return a / jnp.maximum(n, 1.0)


def deterministic_action(kind: str, out) -> jax.Array:
    """The deterministic action of an actor's output, by policy head (the ``policy``
    of policy.json, see :data:`POLICY_HEADS`): argmax of ``categorical`` logits or
    Q-values, tanh of the ``tanh_gaussian`` mean (``out`` is (mean, raw_log_std)), the
    ``gaussian`` mean clipped to [-1, 1] (``out`` is (mean, log_std)), the
    ``gaussian_disc`` mean scaled into the unit disc, tanh of the ``deterministic_tanh``
    output. Any other kind is an error."""
    if kind == "categorical":
        return jnp.argmax(out, axis=-1)
    if kind == "deterministic_tanh":
        return jnp.tanh(out)
    if kind == "tanh_gaussian":
        return jnp.tanh(out[0])
    if kind == "gaussian":
        return jnp.clip(out[0], -1.0, 1.0)
    if kind == "gaussian_disc":
        return unit_disc(out[0])
    raise ValueError(f"unknown policy head {kind!r} (known: {sorted(POLICY_HEADS)})")
