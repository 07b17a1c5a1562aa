"""Env wrappers. The stack is assembled in one place, :func:`wrap`, innermost first:

    NavEnv -> SafetyShield -> ActuationLatency -> SensorNoise -> TrackDropout
           -> ObservationLatency -> HideBeyondGoal -> DomainRandomization
           -> EpisodeStats -> AutoReset

Each realism wrapper is applied only when configured. Why this order: domain
randomization swaps the params every layer inside it sees, so it wraps all of them (a
drawn ``dropout`` or ``shield_distance`` reaches the wrapper that uses it); the shield
acts on the command the motors finally receive (after the actuation delay); noise
corrupts what the sensor measures and the observation delay then holds it back;
the returns beyond the goal are hidden from what finally arrives, as on the robot;
statistics see what the learner sees, and the autoreset restarts every layer at once.
"""

from __future__ import annotations

from jaxnav.config import EnvConfig
from jaxnav.wrappers.autoreset import AutoReset
from jaxnav.wrappers.base import Wrapper, innermost_state, replace_innermost
from jaxnav.wrappers.beyond_goal import HideBeyondGoal
from jaxnav.wrappers.episode_stats import EpisodeStats
from jaxnav.wrappers.realism import (
    ActuationLatency,
    DomainRandomization,
    ObservationLatency,
    SafetyShield,
    SensorNoise,
    TrackDropout,
    max_delay_steps,
)


def wrap(env, cfg: EnvConfig):
    """Apply the configured wrapper stack to a bare env, in the order (and for the reasons)
    the module docstring gives."""
    s = cfg.sensors
    if cfg.safety.shield:
        env = SafetyShield(env)
    if s.act_latency[1] > 0:
        env = ActuationLatency(env, max_delay_steps(s.act_latency, cfg.dt))
    noisy = max(s.range_noise) > 0 or s.dropout > 0 or s.odom_noise > 0
    if noisy or {"dropout", "odom_noise"} & set(cfg.randomize):
        env = SensorNoise(env, s.dropout_value)
    if s.track_dropout > 0 or s.tracks_lost > 0:
        env = TrackDropout(env, s.track_dropout, s.tracks_lost)
    if s.obs_latency[1] > 0:
        env = ObservationLatency(env, max_delay_steps(s.obs_latency, cfg.dt))
    if cfg.observation.hide_beyond_goal > 0:
        env = HideBeyondGoal(env, cfg.observation.hide_beyond_goal)
    if cfg.randomize:
        env = DomainRandomization(env, cfg.randomize)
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
    "TrackDropout",
    "AutoReset",
    "EpisodeStats",
    "HideBeyondGoal",
    "Wrapper",
    "innermost_state",
    "replace_innermost",
    "wrap",
]
