"""Dynamic Window Approach (Fox, Burgard and Thrun 1997) on the robot's own lidar scan.

Each step, for every robot independently (a sensor-based local planner: it reads only
its own latest scan, its goal relative to its pose and its own velocity, never the
other agents' states):

1. **Window.** The velocities ``(v, omega)`` reachable from the current command within
   one ``dt`` under ``max_acc_v`` / ``max_acc_w``, intersected with
   ``[min_v, max_v] x [-max_w, max_w]``, sampled on a ``num_v x num_w`` grid. With a
   discrete action set the candidates are instead the table rows, each taken to the
   velocity the env's acceleration limit actually reaches from the current one.
2. **Rollout.** Each candidate is held for ``horizon`` seconds and sampled at
   ``substeps`` points of its exact arc, in the robot frame.
3. **Obstacles.** The endpoints of the latest scan's beams that returned (a beam at
   ``max_range`` saw nothing). Neighbouring endpoints closer together than the robot's
   diameter plus twice the margin are joined by a segment: the robot cannot pass
   between them anyway, and the segment closes the gaps a sparse scan leaves in a wall
   (24 beams are 0.26 m apart at 1 m).
4. **Admissibility.** The clearance of a candidate is the least distance from its
   rollout points to the obstacles, minus the robot radius. It is rejected if that
   clearance falls below ``safety_margin`` (or below the current clearance, whichever
   is less: a robot that already is closer than the margin may still turn in place or
   back away rather than freeze), or if it could not brake to a stop in the free
   distance ``dist``: admissible only if ``v <= sqrt(2 * dist * max_acc_v)``, where
   ``dist`` is the rollout's arc length plus the end point's remaining clearance (a
   lower bound on the free path along the continuing arc).
5. **Score** (higher is better), each term divided by its sum over the admissible
   candidates (a common reading of Fox et al.'s normalization; unlike min-max scaling
   it keeps each term's relative spread, so a term that barely varies barely counts):

   * heading: ``1 - |angle to goal| / pi`` seen from the rollout's end pose, i.e. the
     alignment of the end heading with the direction from the end point to the goal
     (Fox et al.'s target heading; it also penalizes overshooting the goal);
   * clearance: the rollout clearance, capped at ``clearance_cap`` (free space beyond
     it is not worth detours);
   * speed: the forward speed, as a fraction of ``[min_v, max_v]``.

   The best admissible candidate wins. If none is admissible the robot brakes as hard
   as the window allows and turns towards the goal as fast as it allows.

Holonomic robots are not supported (``ValueError``): the window, the arcs and the
heading term are those of a differential drive; ORCA suits holonomic agents.

Discrete action sets are supported by scoring the table rows (what each reaches in one
step) and returning the best row's index. This suits ``discrete11`` (arcs at full and
half speed). ``discrete5`` has no arcs, only straight-ahead and turns in place: from
rest a turn reaches just ``max_acc_w * dt``, so the one row that moves collects the
whole speed term and usually outscores turning towards a goal that lies to the side;
on 256 default worlds DWA reached the goal in 95% of them with discrete11 (96% with
continuous actions, the same worlds) but in 6% with discrete5.

The default weights were chosen on the default world (random obstacles, TurtleBot3
burger, 24 beams): there DWA reaches the goal in about 96% of worlds with under 1%
collisions, where the obstacle-blind greedy baseline reaches 75% and collides in 25%
(512 worlds, ``python tests/test_dwa.py``). Known limits, both inherent in a
memoryless local planner on a sparse scan: a goal straight behind an obstacle is a
local minimum where the robot may stop facing it (the remaining failures are such
timeouts), and a thin wall seen end-on can hide between two beams until the robot is
too close to avoid its tip (the rare collisions).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxnav.sim.dynamics import command_from_action, limit_acceleration, speed_to_action
from jaxnav.sim.env import NavEnv
from jaxnav.sim.geometry import point_segment_distance_sq, to_frame
from jaxnav.sim.raycast import beam_offsets
from jaxnav.sim.types import EnvParams, EnvState

Controller = Callable[[jax.Array, jax.Array, EnvState, EnvParams], jax.Array]
"""``act(key, obs (N, D), state, params) -> action`` for one world: (N, 2) normalized
continuous actions, or (N,) int32 table indices for a discrete action set."""


def _wrap(angle: jax.Array) -> jax.Array:
    """Angles mapped to [-pi, pi)."""
    return jnp.mod(angle + jnp.pi, 2 * jnp.pi) - jnp.pi


def rollout(v: jax.Array, w: jax.Array, horizon: float, substeps: int) -> jax.Array:
    """Poses along constant-velocity arcs started at the origin heading +x.

    Args:
        v, w: (C,) linear (m/s) and angular (rad/s) velocities.
        horizon: rollout duration (s).
        substeps: number of samples, at ``horizon * k / substeps`` for k = 1..substeps.

    Returns:
        (C, substeps, 3) poses ``x, y, theta`` (m, m, rad), exact on the arc (the chord
        of length ``v*t*sinc(w*t/2)`` along ``w*t/2``, as in the env's integrator).
    """
    t = horizon * jnp.arange(1, substeps + 1, dtype=jnp.float32) / substeps
    half = 0.5 * w[:, None] * t[None, :]
    chord = v[:, None] * t[None, :] * jnp.sinc(half / jnp.pi)  # sinc(x) = sin(pi x)/(pi x)
    return jnp.stack([chord * jnp.cos(half), chord * jnp.sin(half), 2.0 * half], axis=-1)


def scan_obstacles(
    ranges: jax.Array,
    angles: jax.Array,
    max_range: jax.Array,
    join_below: jax.Array,
    full_circle: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """One scan as obstacle segments in the sensor frame.

    Args:
        ranges: (B,) ranges (m); a beam at ``max_range`` or beyond returned nothing.
        angles: (B,) beam angles in the robot frame (rad), in beam order.
        max_range: the lidar's range (m).
        join_below: neighbouring endpoints closer than this (m) are joined.
        full_circle: () bool, the last beam neighbours the first (a 360 degree scan;
            a partial fan's edge beams border its blind sector).

    Returns:
        starts (B, 2), ends (B, 2) (m) and valid (B,) bool: beam b's endpoint, joined to
        beam b+1's when both returned and lie within ``join_below`` of each other (else
        the segment degenerates to the endpoint itself).
    """
    pts = ranges[:, None] * jnp.stack([jnp.cos(angles), jnp.sin(angles)], axis=-1)
    valid = ranges < max_range
    nxt, nxt_valid = jnp.roll(pts, -1, axis=0), jnp.roll(valid, -1)
    nxt_valid = nxt_valid & (full_circle | (jnp.arange(ranges.shape[0]) < ranges.shape[0] - 1))
    gap = jnp.sqrt(jnp.sum((nxt - pts) ** 2, axis=-1))
    join = valid & nxt_valid & (gap < join_below)
    return pts, jnp.where(join[:, None], nxt, pts), valid


def dwa_controller(
    env: NavEnv,
    horizon: float = 1.2,
    substeps: int = 10,
    num_v: int = 7,
    num_w: int = 15,
    heading_weight: float = 1.0,
    clearance_weight: float = 0.5,
    speed_weight: float = 1.0,
    safety_margin: float = 0.08,
    clearance_cap: float = 0.5,
) -> Controller:
    """A DWA controller for ``env`` (differential drive, any action set).

    Args:
        env: the bare :class:`jaxnav.sim.env.NavEnv` (``env.unwrapped`` of a wrapped one).
        horizon: rollout duration (s) each candidate velocity is held for.
        substeps: rollout samples checked for clearance (over ``horizon``).
        num_v, num_w: grid of linear x angular velocities over the dynamic window
            (continuous actions; an odd ``num_w`` keeps the current turn rate a
            candidate unless ``max_w`` clips the window). Ignored for discrete actions,
            whose table rows are the candidates.
        heading_weight, clearance_weight, speed_weight: objective weights (applied to the
            normalized terms; see the module docstring).
        safety_margin: least clearance (m) a rollout may keep to the scan's obstacles.
        clearance_cap: clearance (m) beyond which the clearance term stops growing.

    Returns:
        ``act(key, obs, state, params)`` for one world (jit and vmap it over worlds):
        (N, 2) actions in [-1, 1] for continuous actions, (N,) int32 table indices for
        discrete ones. ``key`` and ``obs`` are unused (the planner is deterministic and
        reads the scan in metres from ``state.scans``).

    Raises:
        ValueError: for holonomic robots.
    """
    if env.kind != "diff":
        raise ValueError(
            f"dwa_controller plans arcs for differential-drive robots; env.kind={env.kind!r} "
            "is not supported (use a holonomic planner such as ORCA, or greedy_action)"
        )
    if horizon <= 0 or substeps < 1 or num_v < 1 or num_w < 1:
        raise ValueError("dwa_controller needs horizon > 0 and substeps, num_v, num_w >= 1")
    continuous = env.actions == "continuous"
    num_beams = env.num_beams
    weights = jnp.asarray([heading_weight, clearance_weight, speed_weight], jnp.float32)

    def candidates(vel: jax.Array, max_v: jax.Array, params: EnvParams) -> jax.Array:
        """(C, 2) candidate velocities (v, omega) reachable from ``vel`` (2,) in one dt:
        a grid over the window, or what each table row reaches."""
        rp, dt = params.robot, params.dt
        if continuous:
            v_hi = jnp.minimum(max_v, vel[0] + rp.max_acc_v * dt)
            v_lo = jnp.minimum(jnp.maximum(rp.min_v, vel[0] - rp.max_acc_v * dt), v_hi)
            w_hi = jnp.minimum(rp.max_w, vel[1] + rp.max_acc_w * dt)
            w_lo = jnp.minimum(jnp.maximum(-rp.max_w, vel[1] - rp.max_acc_w * dt), w_hi)
            vs = jnp.linspace(v_lo, v_hi, num_v) if num_v > 1 else v_hi[None]
            ws = jnp.linspace(w_lo, w_hi, num_w) if num_w > 1 else vel[1:2]
            gv, gw = jnp.meshgrid(vs, ws, indexing="ij")
            return jnp.stack([gv.ravel(), gw.ravel()], axis=-1)
        # the table's commands, and the velocity each one actually reaches in one step
        k = env.table.shape[0]
        cmd = command_from_action(
            env.table, env.kind, env.actions, jnp.broadcast_to(max_v, (k,)), rp.min_v, rp.max_w
        )
        return limit_acceleration(
            jnp.broadcast_to(vel, (k, 2)), cmd, env.kind, dt, rp.max_acc_v, rp.max_acc_w
        )

    def plan_one(
        vel: jax.Array,
        goal: jax.Array,
        ranges: jax.Array,
        lidar_offset: jax.Array,
        radius: jax.Array,
        max_v: jax.Array,
        params: EnvParams,
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        """One robot: vel (2,) current (v, omega), goal (2,) in the robot frame (m),
        ranges (B,) latest scan (m). Returns the candidates (C, 2), their masked scores
        (C,) (-inf where inadmissible) and the fallback velocity (2,)."""
        rp = params.robot
        cand = candidates(vel, max_v, params)
        v, w = cand[:, 0], cand[:, 1]
        poses = rollout(v, w, horizon, substeps)  # (C, K, 3)

        angles = beam_offsets(num_beams, params.lidar.fov) + lidar_offset
        full = params.lidar.fov >= 2 * jnp.pi - 1e-6
        starts, ends, valid = scan_obstacles(
            ranges, angles, params.lidar.max_range, 2.0 * (radius + safety_margin), full
        )

        def gap_at(points: jax.Array) -> jax.Array:
            """(..., 2) points -> (...) clearance of a robot centred there (m)."""
            d2 = point_segment_distance_sq(points[..., None, :], starts, ends)
            d2 = jnp.where(valid, d2, jnp.inf)
            return jnp.sqrt(jnp.min(d2, axis=-1)) - radius

        gap_now = gap_at(jnp.zeros((2,)))
        gaps = gap_at(poses[..., :2])  # (C, K)
        clearance = jnp.min(gaps, axis=-1)
        threshold = jnp.minimum(safety_margin, gap_now - 1e-3)
        arc = jnp.abs(v) * horizon
        free = arc + jnp.maximum(gaps[:, -1] - threshold, 0.0)
        admissible = (clearance >= threshold) & (v * v <= 2.0 * free * rp.max_acc_v + 1e-9)

        end = poses[:, -1]
        to_goal = jnp.arctan2(goal[1] - end[:, 1], goal[0] - end[:, 0])
        heading = 1.0 - jnp.abs(_wrap(to_goal - end[:, 2])) / jnp.pi
        clear = jnp.clip(clearance, 0.0, clearance_cap)
        speed = (v - rp.min_v) / jnp.maximum(max_v - rp.min_v, 1e-9)
        terms = jnp.stack([heading, clear, speed], axis=-1)  # (C, 3), each >= 0
        terms = jnp.where(admissible[:, None], terms, 0.0)
        total = jnp.sum(terms, axis=0)
        # a term equal (zero) for every candidate carries no preference: drop it
        normed = jnp.where(total > 1e-9, terms / jnp.maximum(total, 1e-9), 0.0)
        score = jnp.where(admissible, normed @ weights, -jnp.inf)

        # nothing admissible: brake, and turn towards the goal as fast as one dt allows
        dt = params.dt
        v_stop = jnp.clip(0.0, vel[0] - rp.max_acc_v * dt, vel[0] + rp.max_acc_v * dt)
        bearing = jnp.arctan2(goal[1], goal[0])
        w_turn = jnp.clip(
            jnp.sign(bearing) * rp.max_w, vel[1] - rp.max_acc_w * dt, vel[1] + rp.max_acc_w * dt
        )
        fallback = jnp.stack(
            [jnp.clip(v_stop, rp.min_v, max_v), jnp.clip(w_turn, -rp.max_w, rp.max_w)]
        )
        return cand, score, fallback

    def act(key: jax.Array, obs: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
        del key, obs  # deterministic; reads the scan in metres from the state
        a = state.agents
        goal = to_frame(a.goal - a.pos, a.theta)
        cand, score, fallback = jax.vmap(plan_one, in_axes=(0, 0, 0, 0, 0, 0, None))(
            a.vel, goal, state.scans[:, -1], a.lidar_offset, a.radius, a.max_v, params
        )
        best = jnp.argmax(score, axis=-1)  # (N,)
        any_ok = jnp.isfinite(jnp.max(score, axis=-1))
        if not continuous:
            # the fallback as the table row whose reached velocity is nearest to it, in
            # units of the limits; a speed miss counts 3x a turn miss (braking first)
            scale = jnp.stack(
                [
                    jnp.maximum(a.max_v, 1e-9) / 3.0,
                    jnp.broadcast_to(params.robot.max_w, a.max_v.shape),
                ],
                -1,
            )
            miss = jnp.sum(((cand - fallback[:, None]) / scale[:, None]) ** 2, axis=-1)
            return jnp.where(any_ok, best, jnp.argmin(miss, axis=-1)).astype(jnp.int32)
        chosen = jnp.take_along_axis(cand, best[:, None, None], axis=1)[:, 0]
        vw = jnp.where(any_ok[:, None], chosen, fallback)
        a0 = speed_to_action(vw[:, 0], params.robot.min_v, a.max_v)
        a1 = vw[:, 1] / params.robot.max_w
        return jnp.clip(jnp.stack([a0, a1], axis=-1), -1.0, 1.0)

    return act
