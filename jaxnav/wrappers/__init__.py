"""Env wrappers. The stack is assembled in one place, :func:`wrap`, innermost first:

    NavEnv -> EpisodeStats -> AutoReset

(Sensor noise, latency and the safety shield will sit between NavEnv and
EpisodeStats, so statistics see what the learner sees and a reset restarts them.)
"""

from __future__ import annotations

from jaxnav.config import EnvConfig
from jaxnav.wrappers.autoreset import AutoReset
from jaxnav.wrappers.base import Wrapper, innermost_state, replace_innermost
from jaxnav.wrappers.episode_stats import EpisodeStats

WRAPPER_ORDER = ("EpisodeStats", "AutoReset")


def wrap(env, cfg: EnvConfig):
    """Apply the configured wrapper stack to a bare env."""
    env = EpisodeStats(env)
    if cfg.autoreset:
        env = AutoReset(env)
    return env


__all__ = [
    "AutoReset",
    "EpisodeStats",
    "WRAPPER_ORDER",
    "Wrapper",
    "innermost_state",
    "replace_innermost",
    "wrap",
]
