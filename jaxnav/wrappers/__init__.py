"""Env wrappers. The stack is assembled in one place, :func:`wrap`, innermost first:

    NavEnv -> DomainRandomization -> SafetyShield -> ActuationLatency -> SensorNoise
           -> ObservationLatency -> EpisodeStats -> AutoReset

Each realism wrapper is applied only when configured. Why this order: domain
randomization swaps the params every inner layer sees; the shield acts on the command
the motors finally receive (after the actuation delay); noise corrupts what the sensor
measures and the observation delay then holds it back; statistics see what the learner
sees, and the autoreset restarts every layer at once.
"""

from __future__ import annotations

from jaxnav.config import EnvConfig
from jaxnav.wrappers.autoreset import AutoReset
from jaxnav.wrappers.base import Wrapper, innermost_state, replace_innermost
from jaxnav.wrappers.episode_stats import EpisodeStats
from jaxnav.wrappers.realism import (
    ActuationLatency,
    DomainRandomization,
    ObservationLatency,
    SafetyShield,
    SensorNoise,
    max_delay_steps,
)


def wrap(env, cfg: EnvConfig):
    """Apply the configured wrapper stack to a bare env, in the order (and for the reasons)
    the module docstring gives."""
    s = cfg.sensors
    if cfg.randomize:
        env = DomainRandomization(env, cfg.randomize)
    if cfg.safety.shield:
        env = SafetyShield(env)
    if s.act_latency[1] > 0:
        env = ActuationLatency(env, max_delay_steps(s.act_latency, cfg.dt))
    if max(s.range_noise) > 0 or s.dropout > 0 or s.odom_noise > 0:
        env = SensorNoise(env, s.dropout_value)
    if s.obs_latency[1] > 0:
        env = ObservationLatency(env, max_delay_steps(s.obs_latency, cfg.dt))
    env = EpisodeStats(env)
    if cfg.autoreset:
        env = AutoReset(env)
    return env


__all__ = [
    "ActuationLatency",
    "DomainRandomization",
    "ObservationLatency",
    "SafetyShield",
    "SensorNoise",
    "AutoReset",
    "EpisodeStats",
    "Wrapper",
    "innermost_state",
    "replace_innermost",
    "wrap",
]
