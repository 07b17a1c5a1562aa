"""Robot kinematics: presets, action -> velocity command, and exact integration.

Two models:

* ``diff`` (unicycle / differential drive): command ``(v, omega)``, integrated exactly
  along the circular arc it describes over ``dt``.
* ``holonomic``: command body-frame ``(vx, vy)``, heading fixed; the speed is capped
  at the agent's ``max_v`` (norm, not per axis).

Acceleration limits clip the change of the command per step (per component for
``diff``, by norm for ``holonomic``).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from jaxnav.sim.geometry import norm, rotate


@dataclasses.dataclass(frozen=True)
class DynamicsPreset:
    """A robot model. Ranges are drawn uniformly per agent at reset."""

    kind: str  # "diff" | "holonomic"
    radius: tuple[float, float]  # m
    max_v: tuple[float, float]  # m/s
    min_v: float  # m/s (diff only; < 0 allows reversing)
    max_w: float  # rad/s (diff only)
    max_acc_v: float  # m/s^2
    max_acc_w: float  # rad/s^2


ROBOT_PRESETS: dict[str, DynamicsPreset] = {
    # ROBOTIS TurtleBot3 limits; accelerations as in the Nav2 DWB defaults for the burger.
    "turtlebot3_burger": DynamicsPreset("diff", (0.105, 0.105), (0.22, 0.22), 0.0, 2.84, 2.5, 3.2),
    "turtlebot3_waffle": DynamicsPreset("diff", (0.22, 0.22), (0.26, 0.26), 0.0, 1.82, 2.5, 3.2),
    # CADRL-style holonomic agents (Chen et al. 2017): radius and preferred speed per agent.
    "cadrl": DynamicsPreset("holonomic", (0.2, 0.8), (0.5, 1.5), 0.0, 1.0, 20.0, 20.0),
    "holonomic": DynamicsPreset("holonomic", (0.2, 0.2), (1.0, 1.0), 0.0, 1.0, 5.0, 5.0),
    "unicycle": DynamicsPreset("diff", (0.2, 0.2), (1.0, 1.0), 0.0, 2.0, 5.0, 10.0),
}


def robot_limits(dynamics: str, overrides=None) -> DynamicsPreset:
    """The preset ``dynamics`` with every field that ``overrides`` (an
    :class:`jaxnav.config.RobotConfig`, or None) sets to a value other than None
    replacing the preset's: the one place "preset unless overridden" is decided."""
    preset = ROBOT_PRESETS[dynamics]
    if overrides is None:
        return preset
    changed = {
        f.name: getattr(overrides, f.name)
        for f in dataclasses.fields(overrides)
        if getattr(overrides, f.name) is not None and hasattr(preset, f.name)
    }
    return dataclasses.replace(preset, **changed)


# Discrete action tables, as fractions of the limits: diff (v / max_v, omega / max_w);
# holonomic body-frame (vx, vy) / max_v.
_DIFF_5 = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (-1.0, 0.0)]
_HOLO_5 = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (-1.0, 0.0)]
_TURNS = (-1.0, -0.5, 0.0, 0.5, 1.0)
_DIFF_11 = [(0.0, 0.0)] + [(s, w) for s in (1.0, 0.5) for w in _TURNS]
_HOLO_11 = [(0.0, 0.0)] + [
    (s * math.cos(a * math.pi / 2), s * math.sin(a * math.pi / 2))
    for s in (1.0, 0.5)
    for a in _TURNS
]
ACTION_TYPES = ("continuous", "discrete5", "discrete11")
ACTION_TABLES: dict[tuple[str, str], list[tuple[float, float]]] = {
    ("diff", "discrete5"): _DIFF_5,
    ("holonomic", "discrete5"): _HOLO_5,
    ("diff", "discrete11"): _DIFF_11,
    ("holonomic", "discrete11"): _HOLO_11,
}
"""discrete5: stop, forward, left, right, backward. discrete11: stop, then full and half
speed x five turn rates (diff) or five headings from -90 to +90 degrees (holonomic)."""


def action_table(kind: str, actions: str) -> jax.Array:
    """(K, 2) float32 table of a discrete action set."""
    return jnp.asarray(ACTION_TABLES[(kind, actions)], jnp.float32)


def normalized_action(action: jax.Array, actions: str, table: jax.Array | None) -> jax.Array:
    """Policy output -> (N, 2) normalized command (clipped to [-1, 1] or a table row)."""
    if actions == "continuous":
        return jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0)
    return table[jnp.asarray(action, jnp.int32)]


def command_from_action(
    norm: jax.Array, kind: str, actions: str, max_v: jax.Array, min_v: jax.Array, max_w: jax.Array
) -> jax.Array:
    """(N, 2) normalized command -> (N, 2) physical velocity command.

    Continuous diff drive maps a0 in [-1, 1] affinely onto [min_v, max_v] (no dead
    zone) and a1 onto [-max_w, max_w]. Discrete entries are fractions of the limits
    (so "stop" is exactly zero), with v clipped to [min_v, max_v].
    """
    if kind == "diff":
        if actions == "continuous":
            v = min_v + 0.5 * (norm[:, 0] + 1.0) * (max_v - min_v)
        else:
            v = jnp.clip(norm[:, 0] * max_v, min_v, max_v)
        return jnp.stack([v, norm[:, 1] * max_w], axis=-1)
    vel = norm * max_v[:, None]
    return clip_norm(vel, max_v)


def speed_to_action(v: jax.Array, min_v: jax.Array, max_v: jax.Array) -> jax.Array:
    """The continuous diff-drive action a0 that commands speed ``v`` (the inverse of the
    affine map in :func:`command_from_action`)."""
    return 2.0 * (v - min_v) / jnp.maximum(max_v - min_v, 1e-9) - 1.0


def clip_norm(v: jax.Array, max_norm: jax.Array) -> jax.Array:
    """Scale (N, 2) vectors down to at most ``max_norm`` (N,)."""
    n = norm(v)
    scale = jnp.where(n > max_norm, max_norm / jnp.maximum(n, 1e-12), 1.0)
    return v * scale[:, None]


def limit_acceleration(
    vel: jax.Array, cmd: jax.Array, kind: str, dt: jax.Array, acc_v: jax.Array, acc_w: jax.Array
) -> jax.Array:
    """The velocity actually reached this step from ``vel`` towards ``cmd`` (N, 2)."""
    delta = cmd - vel
    if kind == "diff":
        dv = jnp.clip(delta[:, 0], -acc_v * dt, acc_v * dt)
        dw = jnp.clip(delta[:, 1], -acc_w * dt, acc_w * dt)
        return vel + jnp.stack([dv, dw], axis=-1)
    return vel + clip_norm(delta, jnp.broadcast_to(acc_v * dt, vel.shape[:1]))


def integrate(
    pos: jax.Array, theta: jax.Array, vel: jax.Array, kind: str, dt: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Move for ``dt`` at constant velocity. pos (N, 2), theta (N,), vel (N, 2).

    Differential drive follows the exact arc: the chord has length
    ``v*dt*sinc(omega*dt/2)`` along ``theta + omega*dt/2`` (exact for any omega,
    including 0, with no division).
    """
    if kind == "diff":
        v, w = vel[:, 0], vel[:, 1]
        half = 0.5 * w * dt
        chord = v * dt * jnp.sinc(half / jnp.pi)  # jnp.sinc(x) = sin(pi x) / (pi x)
        mid = theta + half
        new_pos = pos + chord[:, None] * jnp.stack([jnp.cos(mid), jnp.sin(mid)], axis=-1)
        return new_pos, theta + w * dt
    return pos + rotate(vel, theta) * dt, theta


def world_velocity(vel: jax.Array, theta: jax.Array, kind: str) -> jax.Array:
    """(N, 2) world-frame linear velocity of agents with command state ``vel``."""
    if kind == "diff":
        return vel[:, :1] * jnp.stack([jnp.cos(theta), jnp.sin(theta)], axis=-1)
    return rotate(vel, theta)
