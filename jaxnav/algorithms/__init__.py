"""Learners written from scratch with flax and optax.

Every learner offers the same interface to the host loop (:mod:`jaxnav.runner`):
``init(key) -> state``, ``chunk(state) -> (state, metrics)``, ``num_updates``,
``steps_per_update`` (world steps), ``act(actor_params, obs_stats, obs)`` (deterministic),
``policy_params(state) -> (actor_params, obs_stats)``, ``normalizes_obs``, ``policy_kind``
(how the exported actor's output becomes an action) and ``checkpoint_state(state)`` /
``from_checkpoint(template, saved)`` (what a checkpoint stores, e.g. without a buffer).
"""

from __future__ import annotations


def make_algorithm(cfg, env, env_params):
    """The learner named by ``cfg.algo``."""
    if cfg.algo == "ppo":
        from jaxnav.algorithms.ppo.train import PPO

        return PPO(cfg, env, env_params)
    if cfg.algo == "sac":
        from jaxnav.algorithms.sac.train import SAC

        return SAC(cfg, env, env_params)
    raise ValueError(f"unknown algorithm {cfg.algo!r}")
