"""Learners written from scratch with flax and optax.

Every learner implements :class:`jaxnav.algorithms.base.Learner`, the interface the host
loop (:mod:`jaxnav.runner`), export and evaluation rely on. :data:`LEARNERS` names them;
a learner's module is imported only when it is asked for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # importing a learner's module (jax, flax) waits until one is made
    from jaxnav.algorithms.base import Learner

# cfg.algo -> "module:class", imported on first use
LEARNERS = {
    "ppo": "jaxnav.algorithms.ppo.train:PPO",
    "sac": "jaxnav.algorithms.sac.train:SAC",
    "dqn": "jaxnav.algorithms.dqn.train:DQN",
    "td3": "jaxnav.algorithms.td3.train:TD3",
    "ddpg": "jaxnav.algorithms.ddpg.train:DDPG",
}


def learner_class(name: str) -> type:
    """The class of the learner called ``name`` (a key of :data:`LEARNERS`)."""
    if name not in LEARNERS:
        raise ValueError(f"unknown algorithm {name!r}: choose from {sorted(LEARNERS)}")
    module, cls = LEARNERS[name].split(":")
    return getattr(importlib.import_module(module), cls)


def make_algorithm(cfg, env, env_params) -> Learner:
    """The learner named by ``cfg.algo``."""
    return learner_class(cfg.algo)(cfg, env, env_params)


__all__ = ["LEARNERS", "learner_class", "make_algorithm"]
