"""Automatic reset of a world once all its agents are done."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.wrappers.base import Wrapper


class AutoReset(Wrapper):
    """When every agent is terminated or truncated, the world resets in the same step.

    The returned ``obs`` is then the new episode's first observation, while
    ``info["final_obs"]`` always holds the observation the step itself produced (the
    pre-reset one), so learners bootstrap truncated episodes from the true next state.
    ``info["world_done"]`` () says whether the world was reset. ``terminated`` and
    ``truncated`` are those of the finished episode.
    """

    def step(self, key, state, action, params):
        k_step, k_reset = jax.random.split(key)
        obs, next_state, reward, term, trunc, info = self._env.step(k_step, state, action, params)
        done = jnp.all(term | trunc)
        reset_obs, reset_state = self._env.reset(k_reset, params)
        pick = lambda r, s: jnp.where(done, r, s)
        next_state = jax.tree_util.tree_map(pick, reset_state, next_state)
        info = dict(info, final_obs=obs, world_done=done)
        return pick(reset_obs, obs), next_state, reward, term, trunc, info
