"""Tiny environments with known answers, speaking the simulator's interface (the
subset the learners use), to test learners in isolation."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.sim.observation import ObsLayout
from jaxnav.sim.reward import TERMS


class ProbeEnv:
    """One agent; episodes of ``length`` steps; ``reward_fn(obs, action) -> reward``.

    Episodes end by termination (``truncate=False``) or by truncation (the time limit,
    with bootstrapping expected). The observation is ``obs_fn(key)`` at every step.
    """

    num_agents = 1

    def __init__(self, obs_fn, reward_fn, length=1, truncate=False, num_actions=None, obs_size=1):
        self.obs_fn, self.reward_fn = obs_fn, reward_fn
        self.length, self.truncate, self.num_actions = length, truncate, num_actions
        self.obs_size = obs_size
        self.layout = ObsLayout(0, 1, 0)

    def reset(self, key, params):
        return self.obs_fn(key)[None], (jnp.zeros((), jnp.int32), self.obs_fn(key)[None])

    def step(self, key, state, action, params):
        t, obs = state
        reward = jnp.reshape(self.reward_fn(obs[0], action[0]), (1,)).astype(jnp.float32)
        t = t + 1
        end = t >= self.length
        term = jnp.reshape(end & (not self.truncate), (1,))
        trunc = jnp.reshape(end & self.truncate, (1,))
        k1, k2 = jax.random.split(key)
        next_obs = self.obs_fn(k1)[None]
        reset_obs = self.obs_fn(k2)[None]
        info = {
            "active": jnp.ones((1,), bool),
            "final_obs": next_obs,
            "reward_terms": {name: jnp.zeros((1,)) for name in TERMS},
            "episode": {
                "done": end,
                "return": reward,
                "success": jnp.zeros((1,), bool),
                "collision": jnp.zeros((1,), bool),
                "timeout": trunc,
                "length": jnp.reshape(t, (1,)),
            },
        }
        obs_out = jnp.where(end, reset_obs, next_obs)
        return obs_out, (jnp.where(end, 0, t), obs_out), reward, term, trunc, info
