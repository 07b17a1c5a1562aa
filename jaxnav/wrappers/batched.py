"""Stepping a batch of worlds, resetting only the ones that finished.

Under ``jax.vmap`` the :class:`AutoReset` wrapper computes a fresh reset for every world
on every step (a vmapped branch always evaluates both sides), so a training stack pays a
world generation and a second lidar pass per world per step. :func:`batched_step`
lifts the autoreset to the batch: it steps all worlds, then, in rounds of ``slots``
worlds (a ``lax.while_loop`` on the batch), gathers worlds that finished, resets only
those and scatters them back, until none is left. Each world draws the same keys as
under the vmapped wrapper, so both give the same results.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxnav.wrappers.autoreset import AutoReset


def default_slots(num_worlds: int) -> int:
    """Worlds reset per round: 1/32 of the worlds (at least 4, at most all). Trained
    policies finish well under 1% of their worlds per step (one round), random actions
    in the JaxNav-matched grid about 9% (three rounds)."""
    return min(num_worlds, max(4, num_worlds // 32))


def batched_step(env, slots: int | None = None) -> Callable:
    """``step(keys (W, 2), states, actions, params)`` over W worlds, like
    ``jax.vmap(env.step, (0, 0, 0, None))`` but with only finished worlds reset.

    Args:
        env: a (wrapped) env; if its outermost wrapper is not :class:`AutoReset` the
            result is the plain vmapped step.
        slots: worlds reset per round (default :func:`default_slots` of the batch size).
    """
    if not isinstance(env, AutoReset):
        return jax.vmap(env.step, (0, 0, 0, None))
    inner = env._env
    v_step = jax.vmap(inner.step, (0, 0, 0, None))
    v_reset = jax.vmap(inner.reset, (0, None))

    def step(keys, state, action, params):
        w = keys.shape[0]
        p = min(default_slots(w) if slots is None else slots, w)
        k = jax.vmap(jax.random.split)(keys)  # what AutoReset splits each world's key into
        k_step, k_reset = k[:, 0], k[:, 1]
        obs, nxt, reward, term, trunc, info = v_step(k_step, state, action, params)
        done = jnp.all(term | trunc, axis=-1)  # (W,)

        def reset_round(carry):
            left, new_obs, new_state = carry
            idx = jnp.nonzero(left, size=p, fill_value=w)[0]  # (P,), w = an empty slot
            r_obs, r_state = v_reset(k_reset[jnp.minimum(idx, w - 1)], params)
            put = lambda full, part: full.at[idx].set(part, mode="drop")
            new_state = jax.tree_util.tree_map(put, new_state, r_state)
            return left.at[idx].set(False, mode="drop"), put(new_obs, r_obs), new_state

        # rounds of P resets until no finished world is left: none when nothing finished;
        # the reset is compiled once, whatever the number of rounds
        _, new_obs, new_state = jax.lax.while_loop(
            lambda c: jnp.any(c[0]), reset_round, (done, obs, nxt)
        )
        info = dict(info, final_obs=obs, world_done=done)
        return new_obs, new_state, reward, term, trunc, info

    return step


__all__ = ["batched_step", "default_slots"]
