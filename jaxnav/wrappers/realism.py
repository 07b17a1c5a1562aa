"""Sensor and actuator realism as wrappers, each with its own state, all driven by the
step key (pure, jittable, vmappable). Their parameters live in ``EnvParams`` so
:class:`DomainRandomization` can draw them per world.

* :class:`DomainRandomization`: scalar ``EnvParams`` fields drawn per world at reset.
* :class:`SafetyShield`: forward motion stopped when the nearest return in the front
  arc (``params.safety.front_arc``) is under ``safety.stop_distance`` (turning allowed);
  interventions counted in ``info["shield"]`` and rewarded with ``safety.penalty``.
* :class:`ActuationLatency`: the command issued at step t is executed at t + k.
* :class:`SensorNoise`: range noise with std ``a + b * range`` (clipped to the range
  limits), beam dropout, odometry noise on own velocity and goal.
* :class:`TrackDropout`: neighbour tracks missing, per slot and step or for a robot's
  whole episode (an empty neighbour slot; the disc stays on the lidar).
* :class:`ObservationLatency`: the observation returned at step t is that of t - k.

(Range scale drift and the lidar's angular mounting offset are properties of each
robot's sensor and are applied exactly in the simulator's ray casting, drawn per
robot at reset from ``EnvParams.sensors.range_scale`` / ``angle_offset``.)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from jaxnav.sim.dynamics import speed_to_action
from jaxnav.sim.observation import NEIGHBOR_FEATURES
from jaxnav.sim.params import get_path, latency_steps, replace_path
from jaxnav.sim.raycast import beam_offsets
from jaxnav.wrappers.base import Wrapper, innermost_state, own_key

# env.randomize keys -> the EnvParams field each draws (scalars only)
RANDOMIZABLE: dict[str, str] = {
    "dt": "dt",
    "goal_tolerance": "goal_tolerance",
    "min_v": "robot.min_v",
    "max_w": "robot.max_w",
    "max_acc_v": "robot.max_acc_v",
    "max_acc_w": "robot.max_acc_w",
    "lidar_max_range": "lidar.max_range",
    "lidar_min_range": "lidar.min_range",
    "proximity_threshold": "reward.proximity_threshold",
    "clearance": "scenario.clearance",
    "min_goal_distance": "scenario.min_goal_distance",
    "swap_radius": "scenario.swap_radius",
    "dropout": "sensors.dropout",
    "odom_noise": "sensors.odom_noise",
    "shield_distance": "safety.stop_distance",
    "shield_penalty": "safety.penalty",
}


# -- domain randomization ----------------------------------------------------------------
@struct.dataclass
class DRState:
    inner: object
    params: object  # this world's drawn EnvParams


class DomainRandomization(Wrapper):
    """Draws ``ranges`` {name: (lo, hi)} of scalar EnvParams fields (names as in
    :data:`RANDOMIZABLE`) per world at reset and runs the inner env with them until the
    next reset."""

    def __init__(self, env, ranges: dict[str, tuple[float, float]]):
        super().__init__(env)
        self.ranges = dict(ranges)

    def draw(self, key: jax.Array, params):
        keys = jax.random.split(key, max(len(self.ranges), 1))
        for k, (name, (lo, hi)) in zip(keys, sorted(self.ranges.items())):
            path = RANDOMIZABLE[name]
            dtype = get_path(params, path).dtype
            params = replace_path(
                params, path, jax.random.uniform(k, (), minval=lo, maxval=hi).astype(dtype)
            )
        return params

    def reset(self, key, params):
        drawn = self.draw(own_key(key, "randomization"), params)
        obs, inner = self._env.reset(key, drawn)
        return obs, DRState(inner, drawn)

    def step(self, key, state, action, params):
        obs, inner, r, term, trunc, info = self._env.step(key, state.inner, action, state.params)
        return obs, state.replace(inner=inner), r, term, trunc, info


# -- safety shield ---------------------------------------------------------------------
class SafetyShield(Wrapper):
    """Zeroes the forward speed when the nearest return within ``params.safety.front_arc``
    of the heading is under ``safety.stop_distance`` (continuous actions: the command
    that maps to zero speed; discrete: the stop action for rows that drive forward)."""

    def step(self, key, state, action, params):
        env = self.unwrapped
        sim = innermost_state(state)
        offsets = beam_offsets(env.num_beams, params.lidar.fov)
        front = jnp.abs(offsets) <= params.safety.front_arc
        nearest = jnp.min(jnp.where(front[None], sim.scans[:, -1], jnp.inf), axis=-1)
        blocked = (nearest < params.safety.stop_distance) & ~sim.agents.done
        if env.actions == "continuous":
            a = jnp.clip(action, -1.0, 1.0)
            if env.kind == "diff":
                stop = speed_to_action(0.0, params.robot.min_v, sim.agents.max_v)
                forward = a[:, 0] > stop
                new0 = jnp.where(blocked & forward, stop, a[:, 0])
            else:
                forward = a[:, 0] > 0
                new0 = jnp.where(blocked & forward, 0.0, a[:, 0])
            intervened = blocked & forward
            action = a.at[:, 0].set(new0)
        else:
            forward = env.table[action, 0] > 0
            intervened = blocked & forward
            action = jnp.where(intervened, 0, action)
        obs, inner, r, term, trunc, info = self._env.step(key, state, action, params)
        active = info["active"]
        intervened = intervened & active
        r = r + jnp.where(intervened, params.safety.penalty, 0.0)
        info = dict(
            info,
            shield=intervened,
            reward_terms=dict(
                info["reward_terms"], shield=jnp.where(intervened, params.safety.penalty, 0.0)
            ),
        )
        return obs, inner, r, term, trunc, info


# -- latency ---------------------------------------------------------------------------
@struct.dataclass
class LatencyState:
    inner: object
    buffer: jax.Array  # (K + 1, ...) oldest first
    delay: jax.Array  # () int32 steps for this world


def _draw_delay(key, rng):
    return jax.random.randint(key, (), rng[0], rng[1] + 1).astype(jnp.int32)


def _push(buffer, x):
    return jnp.concatenate([buffer[1:], x[None]], axis=0)


class ActuationLatency(Wrapper):
    """Executes the command issued ``delay`` steps ago (``delay`` drawn per world at reset
    within ``act_delay``); until then the robot is commanded to stop. ``max_delay``
    (static) sizes the ring buffer."""

    def __init__(self, env, max_delay: int):
        super().__init__(env)
        self.max_delay = max_delay

    def _stop(self, params, agents):
        """(N, ...) the command that means "stand still" for these agents under the
        runtime ``params`` (domain randomization may move ``robot.min_v``)."""
        env = self.unwrapped
        if env.actions != "continuous":
            return jnp.zeros((env.num_agents,), jnp.int32)
        stop = jnp.zeros((env.num_agents, 2))
        if env.kind == "diff":  # the normalized command meaning v = 0
            stop = stop.at[:, 0].set(speed_to_action(0.0, params.robot.min_v, agents.max_v))
        return stop

    def reset(self, key, params):
        k_delay = own_key(key, "actuation_latency")
        obs, inner = self._env.reset(key, params)
        stop = self._stop(params, innermost_state(inner).agents)
        buf = jnp.repeat(stop[None], self.max_delay + 1, axis=0)
        return obs, LatencyState(inner, buf, _draw_delay(k_delay, params.sensors.act_delay))

    def step(self, key, state, action, params):
        buf = _push(state.buffer, jnp.asarray(action, state.buffer.dtype))
        executed = buf[self.max_delay - state.delay]
        obs, inner, r, term, trunc, info = self._env.step(key, state.inner, executed, params)
        return obs, state.replace(inner=inner, buffer=buf), r, term, trunc, info


class ObservationLatency(Wrapper):
    """Returns the observation from ``delay`` steps ago (drawn per world at reset within
    ``obs_delay``); the first ones repeat the reset observation."""

    def __init__(self, env, max_delay: int):
        super().__init__(env)
        self.max_delay = max_delay

    def reset(self, key, params):
        k_delay = own_key(key, "observation_latency")
        obs, inner = self._env.reset(key, params)
        buf = jnp.repeat(obs[None], self.max_delay + 1, axis=0)
        return obs, LatencyState(inner, buf, _draw_delay(k_delay, params.sensors.obs_delay))

    def step(self, key, state, action, params):
        obs, inner, r, term, trunc, info = self._env.step(key, state.inner, action, params)
        buf = _push(state.buffer, obs)
        return (
            buf[self.max_delay - state.delay],
            state.replace(inner=inner, buffer=buf),
            r,
            term,
            trunc,
            info,
        )


# -- sensor noise ----------------------------------------------------------------------
@struct.dataclass
class NoiseState:
    inner: object
    frames: jax.Array  # (N, F, B) noisy normalized lidar frames, oldest first


class SensorNoise(Wrapper):
    """Noisy lidar (std = a + b * range, clipped to [min_range, max_range]), beam
    dropout reported as ``dropout_value`` (max range, or inf / NaN / 0 like real
    drivers), and odometry noise on the velocity and goal parts of the observation.
    Each frame is noised once, when it is measured; stacked frames keep their noise."""

    def __init__(self, env, dropout_value: str = "max"):
        super().__init__(env)
        self.dropout_value = dropout_value

    def _noisy_scan(self, key, clean, params):
        k_n, k_d = jax.random.split(key)
        a, b = params.sensors.range_noise[0], params.sensors.range_noise[1]
        r = clean + (a + b * clean) * jax.random.normal(k_n, clean.shape)
        r = jnp.clip(r, params.lidar.min_range, params.lidar.max_range) / params.lidar.max_range
        dropped = jax.random.bernoulli(k_d, params.sensors.dropout, clean.shape)
        value = {"max": 1.0, "inf": jnp.inf, "nan": jnp.nan, "zero": 0.0}[self.dropout_value]
        return jnp.where(dropped, value, r)

    def _apply(self, key, obs, frames, params):
        env = self.unwrapped
        sl = env.layout.slices
        lo, hi = sl["lidar"]
        obs = obs.at[:, lo:hi].set(frames.reshape(obs.shape[0], -1))
        k_v, k_d, k_b = jax.random.split(key, 3)
        s = params.sensors.odom_noise
        glo = sl["goal"][0]
        vlo, vhi = sl["velocity"]
        n = obs.shape[0]
        obs = obs.at[:, vlo:vhi].add(s * jax.random.normal(k_v, (n, vhi - vlo)))
        dist = jnp.maximum(obs[:, glo] + s * jax.random.normal(k_d, (n,)), 0.0)
        bearing = jnp.arctan2(obs[:, glo + 2], obs[:, glo + 1]) + s * jax.random.normal(k_b, (n,))
        obs = obs.at[:, glo].set(dist)
        obs = obs.at[:, glo + 1].set(jnp.cos(bearing)).at[:, glo + 2].set(jnp.sin(bearing))
        return obs

    def reset(self, key, params):
        k_scan, k_odom = jax.random.split(own_key(key, "sensor_noise"))
        obs, inner = self._env.reset(key, params)
        clean = innermost_state(inner).scans[:, -1]
        noisy = self._noisy_scan(k_scan, clean, params)
        frames = jnp.repeat(noisy[:, None], self.unwrapped.layout.frame_stack, axis=1)
        return self._apply(k_odom, obs, frames, params), NoiseState(inner, frames)

    def step(self, key, state, action, params):
        k_step, k_scan, k_odom = jax.random.split(key, 3)
        obs, inner, r, term, trunc, info = self._env.step(k_step, state.inner, action, params)
        noisy = self._noisy_scan(k_scan, innermost_state(inner).scans[:, -1], params)
        frames = jnp.concatenate([state.frames[:, 1:], noisy[:, None]], axis=1)
        return (
            self._apply(k_odom, obs, frames, params),
            NoiseState(inner, frames),
            r,
            term,
            trunc,
            info,
        )


# -- neighbour tracks ------------------------------------------------------------------
@struct.dataclass
class TrackState:
    inner: object
    lost: jax.Array  # (N,) bool: this robot gets no neighbour tracks this episode


class TrackDropout(Wrapper):
    """Missing neighbour tracks (``sensors.track_dropout``, ``sensors.tracks_lost``): each
    neighbour slot is emptied (set to the all-zero padding, validity 0) with probability
    ``slot_p`` at each step, and every slot of a robot for its whole episode with
    probability ``lost_p`` (drawn per robot at reset). Only the observation changes: the
    other discs still collide and still show on the lidar, as when a fleet's shared
    odometry or a people tracker drops out while the robots drive on."""

    def __init__(self, env, slot_p: float, lost_p: float):
        super().__init__(env)
        self.slot_p, self.lost_p = float(slot_p), float(lost_p)

    def _apply(self, key, obs, lost):
        lo, hi = self.unwrapped.layout.slices["neighbors"]
        n, k = obs.shape[0], (hi - lo) // NEIGHBOR_FEATURES
        gone = jax.random.bernoulli(key, self.slot_p, (n, k)) | lost[:, None]
        slots = obs[:, lo:hi].reshape(n, k, NEIGHBOR_FEATURES)
        slots = jnp.where(gone[..., None], 0.0, slots)
        return obs.at[:, lo:hi].set(slots.reshape(n, -1))

    def reset(self, key, params):
        k_lost, k_slot = jax.random.split(own_key(key, "track_dropout"))
        obs, inner = self._env.reset(key, params)
        lost = jax.random.bernoulli(k_lost, self.lost_p, (obs.shape[0],))
        return self._apply(k_slot, obs, lost), TrackState(inner, lost)

    def step(self, key, state, action, params):
        obs, inner, r, term, trunc, info = self._env.step(key, state.inner, action, params)
        obs = self._apply(own_key(key, "track_dropout"), obs, state.lost)
        return obs, state.replace(inner=inner), r, term, trunc, info


def max_delay_steps(latency: tuple[float, float], dt: float) -> int:
    """Static ring-buffer size for a latency range in seconds."""
    return latency_steps(latency[1], dt)
