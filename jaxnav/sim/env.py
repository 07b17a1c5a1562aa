"""The navigation environment: composes scenarios, dynamics, collision, lidar, reward
and observation into gymnax-style ``reset`` and ``step`` (pure; jit and vmap them).

Multi-agent first: every array has an agent axis N. Each agent finishes on its own
(goal or collision: ``terminated``); a finished agent is frozen where it stopped, stays
an obstacle for the others, and its later transitions are marked inactive
(``info["active"]``). The time limit truncates all agents still running at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxnav.config import ConfigError, EnvConfig
from jaxnav.scenarios import (
    CIRCLES_NEEDED,
    GENERATORS,
    SCENARIO_NAMES,
    SEGMENTS_NEEDED,
    ScenarioSpec,
    file_generator,
)
from jaxnav.scenarios.common import empty_pedestrians, spawn_pedestrians
from jaxnav.scenarios.pedestrian_file import load_pedestrian_csv
from jaxnav.scenarios.world_file import load_world_file
from jaxnav.sim.collision import KIND_NONE, swept_collision
from jaxnav.sim.dynamics import (
    PRESETS,
    action_table,
    command_from_action,
    integrate,
    limit_acceleration,
    normalized_action,
    world_velocity,
)
from jaxnav.sim.geometry import norm, point_segment_distance, segment_closest_point
from jaxnav.sim.observation import ObsLayout, build_observation, neighbor_features
from jaxnav.sim.raycast import beam_offsets, cast_rays_along
from jaxnav.sim.reward import TERMS, preset_weights, reward_terms
from jaxnav.sim.types import Agents, EnvParams, EnvState, Pedestrians, World

# f(key, state, params) -> (M, 2) desired pedestrian velocities (m/s, world frame); pure
# and jittable. The simulator caps each at the pedestrian's speed and moves it as a
# constant-velocity disc for the step (bouncing off walls, pillars and bounds).
PedestrianPolicy = Callable[[jax.Array, EnvState, EnvParams], jax.Array]


def move_pedestrians(peds: Pedestrians, world: World, dt: jax.Array) -> Pedestrians:
    """Constant-velocity discs, one step on. A disc whose next position would touch a wall,
    box or pillar while moving towards it stays put this step and reflects its velocity
    about the contact normal (the nearest contact); discs also bounce off the bounds."""
    pos = peds.pos + peds.vel * dt
    seg, box = world.segments, world.boxes
    q = segment_closest_point(pos[:, None], seg[None, :, :2], seg[None, :, 2:])  # (M, S, 2)
    q_box = jnp.clip(pos[:, None], box[None, :, 0:2], box[None, :, 2:4])  # (M, K, 2)
    centres = world.circles[None, :, :2]
    normals = pos[:, None] - jnp.concatenate(
        [q, q_box, jnp.broadcast_to(centres, q.shape[:1] + centres.shape[1:])], 1
    )
    dist = norm(normals)
    size = jnp.concatenate([jnp.zeros(seg.shape[0] + box.shape[0]), world.circles[:, 2]])
    mask = jnp.concatenate([world.segment_mask, world.box_mask, world.circle_mask])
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


class NavEnv:
    """2D multi-robot lidar navigation.

    Static (shape-fixing) settings come from the ``EnvConfig``; everything numeric a
    step depends on is in ``EnvParams`` (see :meth:`default_params`).
    """

    def __init__(self, cfg: EnvConfig, pedestrian_policy: PedestrianPolicy | None = None):
        self.cfg = cfg
        preset = PRESETS[cfg.dynamics]
        self.preset = preset
        self.kind = preset.kind
        self.actions = cfg.actions
        self.num_agents = cfg.num_agents
        self.num_beams = cfg.lidar.num_beams
        sc = cfg.scenario
        if sc.name not in SCENARIO_NAMES:
            raise ConfigError(
                "env.scenario.name", f"unknown scenario, choose from {SCENARIO_NAMES}"
            )
        if sc.max_segments < 4:
            raise ConfigError("env.scenario.max_segments", "must be >= 4 (the arena walls)")
        cells = (int(sc.arena[0] // sc.cell_size), int(sc.arena[1] // sc.cell_size))
        blocks = round(sc.grid_fill * cells[0] * cells[1]) if sc.name == "grid" else 0
        self.spec = ScenarioSpec(
            cfg.num_agents,
            sc.max_segments,
            sc.max_circles,
            sc.max_pedestrians,
            sc.max_boxes,
            cells,
            blocks,
            sc.cell_size,
            sc.rooms,
            sc.door_width,
            sc.corridor_width,
            sc.grid_primitive,
        )
        if sc.name in SEGMENTS_NEEDED:  # structured layouts have a fixed number of walls
            need_s, need_c = SEGMENTS_NEEDED[sc.name](self.spec), CIRCLES_NEEDED.get(sc.name, 0)
            if sc.max_segments < need_s:
                raise ConfigError("env.scenario.max_segments", f"{sc.name} needs >= {need_s}")
            if sc.max_circles < need_c:
                raise ConfigError("env.scenario.max_circles", f"{sc.name} needs >= {need_c}")
        if sc.name == "stage4" and sc.num_pedestrians[0] < 1:
            raise ConfigError(
                "env.scenario.num_pedestrians",
                "stage4 has moving obstacles: set e.g. max_pedestrians=4 num_pedestrians=[4,4]",
            )
        if sc.name == "grid":
            if sc.grid_primitive == "boxes" and sc.max_boxes < blocks:
                raise ConfigError(
                    "env.scenario.max_boxes", f"grid with {blocks} blocks needs >= {blocks}"
                )
            if sc.grid_primitive == "segments" and sc.max_segments < 4 + 4 * blocks:
                raise ConfigError(
                    "env.scenario.max_segments",
                    f"grid with {blocks} blocks as segments needs >= {4 + 4 * blocks}",
                )
            if blocks + 2 * cfg.num_agents > cells[0] * cells[1]:
                raise ConfigError("env.scenario.grid_fill", "leaves too few free cells")

        self.ped_motion = sc.pedestrian_motion
        self.pedestrian_policy = pedestrian_policy
        if (pedestrian_policy is None) != (sc.pedestrian_motion != "policy"):
            raise ConfigError(
                "env.scenario.pedestrian_motion",
                "policy goes with make_env(cfg, pedestrian_policy=f), and f only with policy",
            )
        self.ped_track = None
        if sc.pedestrian_motion == "replay":
            self.ped_track = load_pedestrian_csv(sc.pedestrian_file, max(sc.max_pedestrians, 1))
        self.world_file = None
        if sc.name == "file":
            default_r = cfg.robot.radius[1] if cfg.robot.radius else preset.radius[1]
            self.world_file = load_world_file(
                sc.file, cfg.num_agents, sc.max_segments, sc.max_circles, default_r, sc.max_boxes
            )
            self._generate = file_generator(self.world_file)
        else:
            self._generate = GENERATORS[sc.name]
        self.table = None if cfg.actions == "continuous" else action_table(self.kind, cfg.actions)
        self.layout = ObsLayout(
            cfg.lidar.num_beams, cfg.observation.frame_stack, cfg.observation.num_neighbors
        )

    # -- sizes --------------------------------------------------------------------
    @property
    def obs_size(self) -> int:
        return self.layout.size

    @property
    def action_size(self) -> int:
        """2 for continuous actions; 1 (an index) for discrete ones."""
        return 2 if self.actions == "continuous" else 1

    @property
    def num_actions(self) -> int | None:
        """Size of the discrete action set, None for continuous actions."""
        return None if self.table is None else int(self.table.shape[0])

    # -- params -------------------------------------------------------------------
    def default_params(self) -> EnvParams:
        """EnvParams from the config (preset values where the config says None)."""
        c, r, p = self.cfg, self.cfg.robot, self.preset
        f = lambda x: jnp.asarray(x, jnp.float32)
        sc = c.scenario
        arena = self.world_file.arena if self.world_file is not None else sc.arena
        return EnvParams(
            dt=f(c.dt),
            max_steps=jnp.asarray(c.max_steps, jnp.int32),
            goal_tolerance=f(c.goal_tolerance),
            radius=f(r.radius if r.radius is not None else p.radius),
            max_v=f(r.max_v if r.max_v is not None else p.max_v),
            min_v=f(r.min_v if r.min_v is not None else p.min_v),
            max_w=f(r.max_w if r.max_w is not None else p.max_w),
            max_acc_v=f(r.max_acc_v if r.max_acc_v is not None else p.max_acc_v),
            max_acc_w=f(r.max_acc_w if r.max_acc_w is not None else p.max_acc_w),
            lidar_fov=f(c.lidar.fov),
            lidar_max_range=f(c.lidar.max_range),
            lidar_min_range=f(c.lidar.min_range),
            reward_weights=jnp.asarray(preset_weights(c.reward.preset, c.reward.weights)),
            proximity_threshold=f(c.reward.proximity_threshold),
            arena=f(arena),
            num_circles=jnp.asarray(sc.num_circles, jnp.int32),
            num_walls=jnp.asarray(sc.num_walls, jnp.int32),
            circle_radius=f(sc.circle_radius),
            wall_length=f(sc.wall_length),
            clearance=f(sc.clearance),
            min_goal_distance=f(sc.min_goal_distance),
            swap_radius=f(sc.swap_radius),
            lidar_offset=f(c.sensors.angle_offset),
            range_scale=f(c.sensors.range_scale),
            range_noise=f(c.sensors.range_noise),
            dropout=f(c.sensors.dropout),
            obs_delay=jnp.asarray(
                [math.ceil(t / c.dt - 1e-9) for t in c.sensors.obs_latency], jnp.int32
            ),
            act_delay=jnp.asarray(
                [math.ceil(t / c.dt - 1e-9) for t in c.sensors.act_latency], jnp.int32
            ),
            odom_noise=f(c.sensors.odom_noise),
            shield_distance=f(c.safety.stop_distance),
            shield_arc=f(c.safety.front_arc),
            shield_penalty=f(c.safety.penalty),
            num_pedestrians=jnp.asarray(sc.num_pedestrians, jnp.int32),
            pedestrian_speed=f(sc.pedestrian_speed),
            pedestrian_radius=f(sc.pedestrian_radius),
            ped_track=None
            if self.ped_track is None
            else tuple(jnp.asarray(a) for a in self.ped_track),
        )

    def make_bank(self, key: jax.Array, params: EnvParams, size: int) -> EnvParams:
        """Params whose resets draw from ``size`` pre-generated worlds (cheap resets)."""
        keys = jax.random.split(key, size)
        bank = jax.jit(jax.vmap(lambda k: self._generate(k, params, self.spec)))(keys)
        return params.replace(bank=bank)

    def generate(self, key: jax.Array, params: EnvParams) -> tuple[World, Agents, Pedestrians]:
        """A fresh world: from the bank when params carry one, else from the scenario."""
        if params.bank is None:
            return self._generate(key, params, self.spec)
        size = jax.tree_util.tree_leaves(params.bank)[0].shape[0]
        i = jax.random.randint(key, (), 0, size)
        return jax.tree_util.tree_map(lambda x: x[i], params.bank)

    # -- sensing ------------------------------------------------------------------
    def scan(self, world: World, agents: Agents, peds: Pedestrians, params: EnvParams) -> jax.Array:
        """(N, B) lidar ranges in metres; other robots and pedestrians are circles."""
        n = self.num_agents
        circles = jnp.concatenate(
            [
                world.circles,
                jnp.concatenate([agents.pos, agents.radius[:, None]], -1),
                jnp.concatenate([peds.pos, peds.radius[:, None]], -1),
            ]
        )
        offsets = beam_offsets(self.num_beams, params.lidar_fov)
        # the beams' directions in the sensor frame, rotated by each sensor's heading
        co, so = jnp.cos(offsets), jnp.sin(offsets)

        def one(i, origin, theta):
            mask = jnp.concatenate([world.circle_mask, jnp.arange(n) != i, peds.mask])
            heading = theta + agents.lidar_offset[i]
            ch, sh = jnp.cos(heading), jnp.sin(heading)
            return cast_rays_along(
                origin,
                ch * co - sh * so,
                sh * co + ch * so,
                world.segments,
                circles,
                params.lidar_max_range,
                world.segment_mask,
                mask,
                world.boxes,
                world.box_mask,
            )

        ranges = jax.vmap(one)(jnp.arange(n), agents.pos, agents.theta)
        # a drifting range scale (a miscalibrated sensor): the reading is scale * truth
        return jnp.minimum(ranges * agents.range_scale[:, None], params.lidar_max_range)

    def observe(self, state: EnvState, params: EnvParams) -> tuple[jax.Array, jax.Array]:
        """(N, obs_dim) observation and (N,) edge gap to the nearest other disc."""
        a, peds = state.agents, state.peds
        n, m = self.num_agents, peds.pos.shape[0]
        vel_w = world_velocity(a.vel, a.theta, self.kind)
        tile = lambda x: jnp.broadcast_to(x[None], (n, *x.shape))
        other_pos = jnp.concatenate([tile(a.pos), tile(peds.pos)], axis=1)
        other_vel = jnp.concatenate([tile(vel_w), tile(peds.vel)], axis=1)
        other_r = jnp.concatenate([tile(a.radius), tile(peds.radius)], axis=1)
        other_mask = jnp.concatenate(
            [~jnp.eye(n, dtype=bool), jnp.broadcast_to(peds.mask[None], (n, m))], axis=1
        )
        neigh, gap = neighbor_features(
            a.pos,
            a.theta,
            a.radius,
            vel_w,
            other_pos,
            other_vel,
            other_r,
            other_mask,
            self.layout.num_neighbors,
        )
        if self.kind == "diff":
            vel_norm = a.vel / jnp.stack([a.max_v, jnp.broadcast_to(params.max_w, (n,))], -1)
        else:
            vel_norm = a.vel / a.max_v[:, None]
        obs = build_observation(
            state.scans,
            params.lidar_min_range,
            params.lidar_max_range,
            a.pos,
            a.theta,
            a.goal,
            vel_norm,
            state.prev_action,
            a.radius,
            a.max_v,
            neigh,
        )
        return obs, gap

    # -- pedestrians ----------------------------------------------------------------
    def _replayed(self, peds: Pedestrians, params: EnvParams, t: jax.Array, key=None):
        """Pedestrians placed on their recorded tracks at time t (s)."""
        pos, alive = replay_track(params.ped_track, t)
        m = pos.shape[0]
        if key is not None:  # at reset: fresh discs, radii drawn once per episode
            radius = jax.random.uniform(
                key, (m,), minval=params.pedestrian_radius[0], maxval=params.pedestrian_radius[1]
            )
            return empty_pedestrians(m).replace(pos=pos, radius=radius, mask=alive)
        return peds.replace(pos=pos, vel=(pos - peds.pos) / params.dt, mask=alive)

    def move_pedestrians(self, key: jax.Array, state: EnvState, params: EnvParams) -> Pedestrians:
        """The pedestrians one step later, by the configured motion model."""
        if self.ped_motion == "policy":
            want = self.pedestrian_policy(key, state, params)
            cap = state.peds.speed / jnp.maximum(norm(want), 1e-9)
            vel = want * jnp.minimum(cap, 1.0)[:, None]
            return move_pedestrians(state.peds.replace(vel=vel), state.world, params.dt)
        if self.ped_motion == "waypoints":
            return follow_waypoints(state.peds, params.dt)
        if self.ped_motion == "replay":
            return self._replayed(state.peds, params, (state.time + 1) * params.dt)
        return move_pedestrians(state.peds, state.world, params.dt)

    # -- gymnax API ---------------------------------------------------------------
    def reset(self, key: jax.Array, params: EnvParams) -> tuple[jax.Array, EnvState]:
        """Start an episode. Returns obs (N, obs_dim) and the state."""
        k_world, k_off, k_scale, k_peds = jax.random.split(key, 4)
        world, agents, peds = self.generate(k_world, params)
        if self.ped_motion == "replay":
            peds = self._replayed(peds, params, jnp.zeros(()), k_peds)
        elif self.spec.max_pedestrians > 0:
            k = self.cfg.scenario.num_waypoints if self.ped_motion == "waypoints" else 0
            peds = spawn_pedestrians(k_peds, self.spec.max_pedestrians, params, world, agents, k)
        n = self.num_agents
        agents = agents.replace(  # per-robot sensor calibration for this episode
            lidar_offset=jax.random.uniform(
                k_off, (n,), minval=params.lidar_offset[0], maxval=params.lidar_offset[1]
            ),
            range_scale=jax.random.uniform(
                k_scale, (n,), minval=params.range_scale[0], maxval=params.range_scale[1]
            ),
        )
        ranges = self.scan(world, agents, peds, params)
        scans = jnp.repeat(ranges[:, None], self.layout.frame_stack, axis=1)
        state = EnvState(
            world=world,
            agents=agents,
            peds=peds,
            time=jnp.zeros((), jnp.int32),
            prev_action=jnp.zeros((self.num_agents, 2)),
            scans=scans,
        )
        obs, _ = self.observe(state, params)
        return obs, state

    def step(self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams):
        """Advance every agent by ``params.dt``.

        Args:
            key: used only by a policy-driven pedestrian model (wrappers draw their
                noise from it too); kept for the gymnax signature.
            action: (N, 2) in [-1, 1] (continuous) or (N,) int (discrete).

        Returns:
            obs (N, obs_dim), state, reward (N,), terminated (N,) (goal or collision, this
            step or earlier), truncated (N,) (time limit, not terminated), info with
            ``active`` (N,) (the agent was running at the start of the step: its
            transition counts), ``success``/``collision`` (N,) (happened this step),
            ``collision_kind`` (N,), ``reward_terms`` {name: (N,) weighted term}.
        """
        a, world = state.agents, state.world
        active = ~a.done
        norm_act = jnp.where(
            active[:, None], normalized_action(action, self.actions, self.table), 0.0
        )
        cmd = command_from_action(
            norm_act, self.kind, self.actions, a.max_v, params.min_v, params.max_w
        )
        vel = limit_acceleration(
            a.vel, cmd, self.kind, params.dt, params.max_acc_v, params.max_acc_w
        )
        vel = jnp.where(active[:, None], vel, 0.0)
        p1, th1 = integrate(a.pos, a.theta, vel, self.kind, params.dt)
        peds = self.move_pedestrians(key, state, params)
        kind = swept_collision(
            a.pos, p1, a.radius, world, state.peds.pos, peds.pos, peds.radius, peds.mask
        )
        collided = active & (kind != KIND_NONE)
        reached = (
            active
            & ~collided
            & (point_segment_distance(a.goal, a.pos, p1) <= params.goal_tolerance)
        )
        # A collided robot stays where it was (it never passes through the obstacle).
        pos = jnp.where(collided[:, None], a.pos, p1)
        theta = jnp.where(collided, a.theta, th1)
        finished = collided | reached
        agents = a.replace(
            pos=pos,
            theta=theta,
            vel=jnp.where(finished[:, None], 0.0, vel),
            done=a.done | finished,
            success=a.success | reached,
            collision=jnp.where(collided, kind, a.collision),
        )
        ranges = self.scan(world, agents, peds, params)
        scans = jnp.concatenate([state.scans[:, 1:], ranges[:, None]], axis=1)
        new_state = state.replace(
            agents=agents, peds=peds, time=state.time + 1, prev_action=norm_act, scans=scans
        )
        obs, gap = self.observe(new_state, params)
        omega = vel[:, 1] if self.kind == "diff" else jnp.zeros_like(vel[:, 0])
        terms = reward_terms(
            reached,
            collided,
            norm(a.goal - a.pos),
            norm(agents.goal - agents.pos),
            omega,
            gap,
            active,
            params.proximity_threshold,
        )
        weighted = terms * params.reward_weights[None, :]
        reward = jnp.sum(weighted, axis=-1)
        terminated = agents.done
        truncated = (new_state.time >= params.max_steps) & ~terminated
        info = {
            "active": active,
            "success": reached,
            "collision": collided,
            "collision_kind": jnp.where(collided, kind, KIND_NONE),
            "reward_terms": {t: weighted[:, k] for k, t in enumerate(TERMS)},
        }
        return obs, new_state, reward, terminated, truncated, info


__all__ = ["NavEnv", "PedestrianPolicy", "move_pedestrians"]
