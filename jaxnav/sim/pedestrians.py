"""Pedestrian motion models: a small registry, one entry per ``env.scenario.pedestrian_motion``.

A model says how the pedestrians start an episode (``reset``) and how they move one step
(``step``); both are pure and jittable. Registered here:

* ``constant``: constant-velocity discs bouncing off walls, boxes, pillars and bounds.
* ``waypoints``: each disc walks a loop of ``num_waypoints`` random targets.
* ``replay``: positions interpolated from recorded tracks (``params.ped_track``).
* ``policy``: a user function ``(key, state, params) -> (M, 2)`` desired velocities
  (see :data:`PedestrianPolicy`), capped at each disc's speed and moved like ``constant``;
  each disc carries a loop of ``num_waypoints`` targets (``peds.waypoints``, current one
  ``peds.wp_index``, advanced when reached) the policy may steer to, as the ORCA crowd
  of ``jaxnav.eval``'s ``crowd-N`` suites does.

Add a model with :func:`register_motion` (for example a reactive crowd model).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from jaxnav.scenarios.common import empty_pedestrians, spawn_pedestrians
from jaxnav.sim.geometry import norm, segment_closest_point
from jaxnav.sim.grid import grid_nearest
from jaxnav.sim.types import Agents, EnvParams, EnvState, Pedestrians, World

# f(key, state, params) -> (M, 2) desired pedestrian velocities (m/s, world frame); pure
# and jittable. The simulator caps each at the pedestrian's speed and moves it as a
# constant-velocity disc for the step (bouncing off walls, pillars and bounds).
PedestrianPolicy = Callable[[jax.Array, EnvState, EnvParams], jax.Array]


@dataclasses.dataclass(frozen=True)
class MotionContext:
    """Static facts a motion model may use: the padded pedestrian count M, the loop
    length (only ``waypoints`` draws loops) and the user's policy for ``policy``."""

    max_pedestrians: int
    num_waypoints: int = 0
    policy: PedestrianPolicy | None = None


# reset(key, params, world, agents, ctx) -> Pedestrians (M padded discs)
ResetFn = Callable[[jax.Array, EnvParams, World, Agents, MotionContext], Pedestrians]
# step(key, state, params, ctx) -> Pedestrians one step of params.dt later
StepFn = Callable[[jax.Array, EnvState, EnvParams, MotionContext], Pedestrians]


@dataclasses.dataclass(frozen=True)
class PedestrianMotion:
    """A registered motion model. ``needs_policy``: only valid with a user policy."""

    name: str
    reset: ResetFn
    step: StepFn
    needs_policy: bool = False


MOTIONS: dict[str, PedestrianMotion] = {}


def register_motion(motion: PedestrianMotion) -> PedestrianMotion:
    """Add a motion model to :data:`MOTIONS` (its name becomes a valid
    ``env.scenario.pedestrian_motion``)."""
    MOTIONS[motion.name] = motion
    return motion


def bounce(peds: Pedestrians, world: World, dt: jax.Array, grids: Any = None) -> Pedestrians:
    """Constant-velocity discs, one step on. A disc whose next position would touch a wall,
    box, pillar (or a blocked cell of the world's map, with ``grids``) while moving towards
    it stays put this step and reflects its velocity about the contact normal (the nearest
    contact); discs also bounce off the bounds."""
    pos = peds.pos + peds.vel * dt
    seg, box = world.segments, world.boxes
    q = segment_closest_point(pos[:, None], seg[None, :, :2], seg[None, :, 2:])  # (M, S, 2)
    q_box = jnp.clip(pos[:, None], box[None, :, 0:2], box[None, :, 2:4])  # (M, K, 2)
    centres = jnp.broadcast_to(world.circles[None, :, :2], q.shape[:1] + world.circles[:, :2].shape)
    contacts = [q, q_box, centres]
    size = [jnp.zeros(seg.shape[0] + box.shape[0]), world.circles[:, 2]]
    mask = [world.segment_mask, world.box_mask, world.circle_mask]
    if grids is not None:  # the nearest blocked cell, as one more contact
        _, q_grid = grid_nearest(grids, jnp.maximum(world.grid, 0), pos)
        contacts.append(q_grid[:, None])
        size.append(jnp.zeros(1))
        mask.append((world.grid >= 0)[None])
    normals = pos[:, None] - jnp.concatenate(contacts, 1)
    dist = norm(normals)
    size, mask = jnp.concatenate(size), jnp.concatenate(mask)
    gap = jnp.where(mask[None], dist - size[None], jnp.inf) - peds.radius[:, None]  # (M, P)
    j = jnp.argmin(gap, axis=-1)
    n = jnp.take_along_axis(normals, j[:, None, None], axis=1)[:, 0]
    n = n / jnp.maximum(norm(n), 1e-9)[:, None]
    towards = jnp.sum(peds.vel * n, -1)
    hit = (jnp.min(gap, axis=-1) < 0) & (towards < 0)
    vel = jnp.where(hit[:, None], peds.vel - 2 * towards[:, None] * n, peds.vel)
    pos = jnp.where(hit[:, None], peds.pos, pos)
    lo = world.bounds[None, 0:2] + peds.radius[:, None]
    hi = world.bounds[None, 2:4] - peds.radius[:, None]
    vel = jnp.where(pos < lo, jnp.abs(vel), jnp.where(pos > hi, -jnp.abs(vel), vel))
    return peds.replace(pos=jnp.clip(pos, lo, hi), vel=vel)


def follow_waypoints(peds: Pedestrians, dt: jax.Array) -> Pedestrians:
    """Each disc walks at its speed towards its current waypoint, moving on to the next
    (cyclically) when it gets there within the step."""
    k = peds.waypoints.shape[1]
    target = jnp.take_along_axis(peds.waypoints, peds.wp_index[:, None, None], axis=1)[:, 0]
    d = target - peds.pos
    dist = norm(d)
    reach = peds.speed * dt
    arrived = dist <= reach
    step = d * (reach / jnp.maximum(dist, 1e-9))[:, None]
    pos = jnp.where(arrived[:, None], target, peds.pos + step)
    index = jnp.where(arrived, (peds.wp_index + 1) % k, peds.wp_index)
    return peds.replace(pos=pos, vel=(pos - peds.pos) / dt, wp_index=index)


def replay_track(track: tuple, t: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(M, 2) positions at time ``t`` (s) interpolated from recorded tracks
    ``(times (M, T), xy (M, T, 2), t_start (M,), t_end (M,))``, and (M,) whether each
    pedestrian is present (between its first and last timestamp)."""
    times, xy, t_start, t_end = track
    interp = jax.vmap(lambda ts, v: jnp.interp(t, ts, v), (0, 0))
    pos = jnp.stack([interp(times, xy[..., 0]), interp(times, xy[..., 1])], axis=-1)
    return pos, (t >= t_start) & (t <= t_end)


# -- the registered models ------------------------------------------------------------
def _spawn(key, params, world, agents, ctx: MotionContext, waypoints: int = 0):
    if ctx.max_pedestrians == 0:
        return empty_pedestrians(0)
    return spawn_pedestrians(key, ctx.max_pedestrians, params, world, agents, waypoints)


def _replay_reset(key, params, world, agents, ctx):
    pos, alive = replay_track(params.ped_track, jnp.zeros(()))
    m = pos.shape[0]
    r = params.scenario.pedestrian_radius
    radius = jax.random.uniform(key, (m,), minval=r[0], maxval=r[1])  # once per episode
    return empty_pedestrians(m).replace(pos=pos, radius=radius, mask=alive)


def _replay_step(key, state, params, ctx):
    pos, alive = replay_track(params.ped_track, (state.time + 1) * params.dt)
    peds = state.peds
    return peds.replace(pos=pos, vel=(pos - peds.pos) / params.dt, mask=alive)


def _policy_step(key, state, params, ctx):
    want = ctx.policy(key, state, params)
    cap = state.peds.speed / jnp.maximum(norm(want), 1e-9)
    vel = want * jnp.minimum(cap, 1.0)[:, None]
    peds = bounce(state.peds.replace(vel=vel), state.world, params.dt, params.grids)
    if peds.waypoints.shape[1] == 0:
        return peds
    # the loop's targets are the policy's goals: move on once the disc covers one
    k = peds.waypoints.shape[1]
    target = jnp.take_along_axis(peds.waypoints, peds.wp_index[:, None, None], axis=1)[:, 0]
    arrived = norm(target - peds.pos) <= peds.radius
    return peds.replace(wp_index=jnp.where(arrived, (peds.wp_index + 1) % k, peds.wp_index))


register_motion(
    PedestrianMotion(
        "constant",
        _spawn,
        lambda key, state, params, ctx: bounce(state.peds, state.world, params.dt, params.grids),
    )
)
register_motion(
    PedestrianMotion(
        "waypoints",
        lambda key, params, world, agents, ctx: _spawn(
            key, params, world, agents, ctx, ctx.num_waypoints
        ),
        lambda key, state, params, ctx: follow_waypoints(state.peds, params.dt),
    )
)
register_motion(PedestrianMotion("replay", _replay_reset, _replay_step))
register_motion(
    PedestrianMotion(
        "policy",
        # loops of num_waypoints targets: goals a policy may steer to (peds.wp_index)
        lambda key, params, world, agents, ctx: _spawn(
            key, params, world, agents, ctx, ctx.num_waypoints
        ),
        _policy_step,
        needs_policy=True,
    )
)


__all__ = [
    "MOTIONS",
    "MotionContext",
    "PedestrianMotion",
    "PedestrianPolicy",
    "bounce",
    "follow_waypoints",
    "register_motion",
    "replay_track",
]
