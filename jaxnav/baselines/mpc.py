"""A privileged sampling MPC: the robot knows where every moving disc is going.

Each step, for every robot independently:

1. **Prediction.** The pedestrians are rolled ``horizon`` steps ahead with the world's
   own motion model (:meth:`jaxnav.sim.env.NavEnv.move_pedestrians`), from their true
   state: for the motions that ignore the robots (``constant`` bouncing discs,
   ``waypoints``, ``replay``) that *is* their future, exactly; for reactive ones
   (``policy``) it is their response to robots that stand still. The other robots keep
   their current world-frame velocity.
2. **Candidates.** Two-segment command sequences: one ``(v, omega)`` held for
   ``switch`` steps, then another for the rest of the horizon, each from a grid of
   :data:`~jaxnav.deploy.dodge.SPEEDS` x :data:`~jaxnav.deploy.dodge.TURNS` (fractions of
   ``max_v`` and ``max_w``): 441 sequences by
   default, including "wait, then go" and "turn away, then come back".
3. **Rollout.** Each sequence through the simulator's own acceleration limit and arc
   integrator, and its swept collision test (:func:`jaxnav.sim.collision.swept_collision`)
   against the static map and the predicted discs, step by step.
4. **Cost** (seconds, lower is better): the arrival time if it reaches the goal before
   any collision; otherwise, if it is free for the whole horizon, the horizon plus a
   time-to-go estimate from its end pose (distance over ``max_v`` plus the turn towards
   the goal over ``max_w``; straight-line, so it suits open rooms more than mazes) plus
   ``margin_weight`` s per m the sequence comes nearer than ``margin`` to a moving disc;
   a sequence that collides costs 1000 s less its collision time (hit as late as
   possible if every way hits). The first command of the cheapest sequence is sent.

This is an *oracle* baseline, not a deployable planner: it reads the true state of
every disc and the static map (``state``), which no onboard sensor gives. It answers
what a controller that knows the discs' future, replans every step and looks
``horizon`` steps ahead reaches, beside the success ceiling of
:mod:`jaxnav.eval.feasibility` (any controller, knowing the whole future) and the
policies that see only their lidar. Differential drive with continuous actions only.

Cost: about ``C * horizon`` swept tests a robot a step (8820 by default).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxnav.deploy.dodge import sequence_cost, sequences
from jaxnav.sim.collision import KIND_NONE, swept_collision
from jaxnav.sim.dynamics import integrate, limit_acceleration, speed_to_action, world_velocity
from jaxnav.sim.env import NavEnv
from jaxnav.sim.geometry import norm, point_segment_distance
from jaxnav.sim.types import EnvParams, EnvState


def command_sequences(horizon: int, switch: int) -> jax.Array:
    """(C, horizon, 2) candidate commands (:func:`jaxnav.deploy.dodge.sequences`)."""
    return sequences(horizon, switch, jnp)


def discs_now(env: NavEnv, state: EnvState) -> tuple[jax.Array, ...]:
    """Every moving disc of one world now, the pedestrians then the robots: positions
    (M + N, 2) m, world-frame velocities (M + N, 2) m/s (a finished robot's zero), radii
    (M + N,) m and mask (M + N,) bool (pedestrians: ``peds.mask``; robots: present)."""
    peds, a = state.peds, state.agents
    vel_w = jnp.where(a.done[:, None], 0.0, world_velocity(a.vel, a.theta, env.kind))
    return (
        jnp.concatenate([peds.pos, a.pos]),
        jnp.concatenate([peds.vel, vel_w]),
        jnp.concatenate([peds.radius, a.radius]),
        jnp.concatenate([peds.mask, a.present]),
    )


def predicted_tracks(
    env: NavEnv,
    key: jax.Array,
    state: EnvState,
    params: EnvParams,
    horizon: int,
    predict: str = "model",
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Where the moving discs of one world will be: the pedestrians then the robots.

    Returns:
        tracks (horizon + 1, M + N, 2) m (row 0: now), radii (M + N,) m and mask
        (M + N,) bool (pedestrians: ``peds.mask``; robots: present). Pedestrians step by
        the world's motion model (``predict="model"``) or keep their current velocity
        (``"constant"``); robots keep their current world-frame velocity (a finished one
        stays put).
    """
    pos, vel, radius, mask = discs_now(env, state)
    m = state.peds.pos.shape[0]
    t = params.dt * jnp.arange(horizon + 1, dtype=jnp.float32)
    if predict == "model":

        def one(st, _):
            peds = env.move_pedestrians(key, st, params)
            return st.replace(peds=peds, time=st.time + 1), peds.pos

        _, ahead = jax.lax.scan(one, state, None, length=horizon)
        peds = jnp.concatenate([state.peds.pos[None], ahead])
    else:
        peds = pos[None, :m] + t[:, None, None] * vel[None, :m]
    robots = pos[None, m:] + t[:, None, None] * vel[None, m:]
    return jnp.concatenate([peds, robots], axis=1), radius, mask


def mpc_controller(
    env: NavEnv,
    horizon: int = 20,
    switch: int = 5,
    margin: float = 0.05,
    margin_weight: float = 20.0,
    predict: str = "model",
) -> Callable[[jax.Array, jax.Array, EnvState, EnvParams], jax.Array]:
    """The privileged MPC for ``env`` (differential drive, continuous actions).

    Args:
        env: the bare :class:`jaxnav.sim.env.NavEnv`.
        horizon: look-ahead (steps of ``dt``).
        switch: steps the first command of a sequence is held (``1 <= switch <
            horizon``).
        margin: clearance (m) from moving discs below which a sequence pays
            ``margin_weight`` s per m.
        margin_weight: see ``margin``.
        predict: ``model``: the pedestrians move by the world's motion model (their
            true future where they ignore the robots); ``constant``: each keeps its
            current velocity in a straight line (what a tracker without the motion
            model gives: no bounces).

    Returns:
        ``act(key, obs, state, params) -> (N, 2)`` normalized actions for one world
        (jit and vmap it over worlds); ``obs`` is unused.

    Raises:
        ValueError: for holonomic robots, discrete actions or a bad horizon.
    """
    if env.kind != "diff" or env.actions != "continuous":
        raise ValueError(
            "mpc_controller plans (v, omega) sequences for differential-drive robots with "
            f"continuous actions; got kind={env.kind!r}, actions={env.actions!r}"
        )
    if predict not in ("model", "constant"):
        raise ValueError(f"mpc_controller predict must be model or constant, got {predict!r}")
    if not 1 <= switch < horizon:
        raise ValueError(f"mpc_controller needs 1 <= switch < horizon, got {switch}, {horizon}")
    seqs = command_sequences(horizon, switch)  # (C, H, 2)
    n = env.num_agents

    def plan_one(i, state: EnvState, params: EnvParams, tracks, radius, mask) -> jax.Array:
        """Robot ``i``'s command (2,) ``(v, omega)``."""
        a, rp, dt = state.agents, params.robot, params.dt
        m = state.peds.pos.shape[0]
        mask = mask & (jnp.arange(mask.shape[0]) != m + i)  # not itself
        c = seqs.shape[0]
        cmd = seqs * jnp.stack([a.max_v[i], rp.max_w])  # (C, H, 2)
        cmd = cmd.at[..., 0].set(jnp.clip(cmd[..., 0], rp.min_v, a.max_v[i]))
        r_i = a.radius[i][None]
        goal = a.goal[i]

        def hit(p0, p1, o0, o1):
            return swept_collision(
                p0[None], p1[None], r_i, state.world, o0, o1, radius, mask, params.grids
            )[0]

        def step(carry, k):
            pos, theta, vel = carry
            vel = limit_acceleration(vel, cmd[:, k], env.kind, dt, rp.max_acc_v, rp.max_acc_w)
            p1, th1 = integrate(pos, theta, vel, env.kind, dt)
            kind = jax.vmap(hit, in_axes=(0, 0, None, None))(pos, p1, tracks[k], tracks[k + 1])
            arrive = point_segment_distance(goal[None], pos, p1) <= params.goal_tolerance
            gap = norm(p1[:, None] - tracks[k + 1][None]) - radius[None] - r_i
            gap = jnp.min(jnp.where(mask[None], gap, jnp.inf), axis=-1)
            return (p1, th1, vel), (kind != KIND_NONE, arrive, gap)

        init = (
            jnp.broadcast_to(a.pos[i], (c, 2)),
            jnp.broadcast_to(a.theta[i], (c,)),
            jnp.broadcast_to(a.vel[i], (c, 2)),
        )
        (pos, theta, _), (col, arr, gap) = jax.lax.scan(step, init, jnp.arange(horizon))
        steps = jnp.arange(1, horizon + 1, dtype=jnp.float32)[:, None]  # (H, 1)
        first_col = jnp.min(jnp.where(col, steps, jnp.inf), axis=0)  # (C,)
        first_arr = jnp.min(jnp.where(arr & ~col, steps, jnp.inf), axis=0)
        arrived = first_arr < first_col
        # the margin counts only up to the arrival (after it the robot is gone)
        before = steps <= jnp.minimum(first_arr, horizon)[None]
        closest = jnp.min(jnp.where(before, gap, jnp.inf), axis=0)
        cost = sequence_cost(
            jnp.where(arrived, first_arr, jnp.inf),
            first_col,
            closest,
            goal[None] - pos,
            theta,
            a.max_v[i],
            rp.max_w,
            horizon,
            dt,
            margin,
            margin_weight,
            jnp,
        )
        return cmd[jnp.argmin(cost), 0]

    def act(key: jax.Array, obs: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
        del obs  # privileged: reads the true state
        tracks, radius, mask = predicted_tracks(env, key, state, params, horizon, predict)
        vw = jax.vmap(plan_one, in_axes=(0, None, None, None, None, None))(
            jnp.arange(n), state, params, tracks, radius, mask
        )
        a0 = speed_to_action(vw[:, 0], params.robot.min_v, state.agents.max_v)
        return jnp.clip(jnp.stack([a0, vw[:, 1] / params.robot.max_w], axis=-1), -1.0, 1.0)

    return act
