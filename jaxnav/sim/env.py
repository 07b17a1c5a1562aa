"""The navigation environment: composes scenarios, dynamics, collision, lidar, reward
and observation into gymnax-style ``reset`` and ``step`` (pure; jit and vmap them).

Multi-agent first: every array has an agent axis N. Each agent finishes on its own
(goal or collision: ``terminated``); a finished agent is frozen where it stopped, stays
an obstacle for the others, and its later transitions are marked inactive
(``info["active"]``). The time limit truncates all agents still running at once.

With ``env.agents_range`` the N slots are the most robots a world holds: each world
draws how many are present at reset, and an absent slot is done from the start (never
active) and invisible (``Agents.present``: no lidar return, no collision, no
neighbour slot, no episode statistic).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.config import ConfigError, EnvConfig
from jaxnav.scenarios import file_generator, scenario, spec_of
from jaxnav.scenarios.mixture import Mixture, entry_params
from jaxnav.scenarios.pedestrian_file import load_pedestrian_csv
from jaxnav.scenarios.world_file import load_world_file
from jaxnav.sim.collision import KIND_NONE, swept_collision
from jaxnav.sim.dynamics import (
    action_table,
    command_from_action,
    integrate,
    limit_acceleration,
    normalized_action,
    robot_limits,
    world_velocity,
)
from jaxnav.sim.geodesic import distance_field, lookup
from jaxnav.sim.geometry import norm, point_segment_distance
from jaxnav.sim.grid import cast_rays_grid, ray_steps
from jaxnav.sim.observation import (
    PEDESTRIAN_FLAG,
    ROBOT_FLAG,
    ObsLayout,
    build_observation,
    neighbor_features,
)
from jaxnav.sim.params import env_params
from jaxnav.sim.pedestrians import MOTIONS, MotionContext, PedestrianPolicy
from jaxnav.sim.raycast import beam_offsets, cast_rays_along
from jaxnav.sim.reward import TERMS, reward_terms
from jaxnav.sim.types import Agents, EnvParams, EnvState, Pedestrians, World


class NavEnv:
    """2D multi-robot lidar navigation.

    Static (shape-fixing) settings come from the ``EnvConfig``; everything numeric a
    step depends on is in ``EnvParams`` (see :meth:`default_params`).
    """

    def __init__(self, cfg: EnvConfig, pedestrian_policy: PedestrianPolicy | None = None):
        self.cfg = cfg
        self.robot = robot_limits(cfg.dynamics, cfg.robot)  # preset unless overridden
        self.kind = self.robot.kind
        self.actions = cfg.actions
        self.num_agents = cfg.num_agents
        self.num_beams = cfg.lidar.num_beams
        sc = cfg.scenario
        if sc.max_segments < 4:
            raise ConfigError("env.scenario.max_segments", "must be >= 4 (the arena walls)")
        self.spec = spec_of(cfg)
        self.world_file, self.mixture = None, None
        if sc.mix:  # every world draws one of several scenarios (padded to one shape)
            self.mixture = Mixture(cfg, self.robot.radius[1], self._max_step())
            self.spec, self._generate = self.mixture.spec, self.mixture.generate
        elif sc.name == "file":
            self.world_file = load_world_file(
                sc.file,
                cfg.num_agents,
                sc.max_segments,
                sc.max_circles,
                self.robot.radius[1],
                sc.max_boxes,
            )
            self._generate = file_generator(self.world_file)
        else:
            registered = scenario(sc.name)
            registered.check(cfg, self.spec)
            self._generate = registered.generate
        self.grids, self.grid_steps = None, 0
        if self.mixture is not None:
            self.grids = self.mixture.grids
        elif sc.name == "map":
            from jaxnav.scenarios.map_world import load_maps

            self.grids = load_maps(cfg, self.robot.radius[1], self._max_step())
        if self.grids is not None:
            # lidar steps: the farthest a drifting sensor's beam reaches, finest map
            reach = cfg.lidar.max_range / min(cfg.sensors.range_scale[0], 1.0)
            self.grid_steps = ray_steps(reach, float(np.min(np.asarray(self.grids.resolution))))
        self.motion = MOTIONS[sc.pedestrian_motion]
        if (pedestrian_policy is not None) != self.motion.needs_policy:
            raise ConfigError(
                "env.scenario.pedestrian_motion",
                "policy goes with make_env(cfg, pedestrian_policy=f), and f only with policy",
            )
        m = self.spec.max_pedestrians  # a mixture's: the largest over its entries
        self.motion_ctx = MotionContext(m, sc.num_waypoints, pedestrian_policy)
        self.ped_track = None
        if sc.pedestrian_motion == "replay":
            self.ped_track = load_pedestrian_csv(sc.pedestrian_file, max(m, 1))
        self.table = None if cfg.actions == "continuous" else action_table(self.kind, cfg.actions)
        self.layout = ObsLayout(
            cfg.lidar.num_beams, cfg.observation.frame_stack, cfg.observation.num_neighbors
        )
        # the geodesic term's distance fields cost a grid relaxation per robot at reset:
        # only built when the term counts (weights are static: not in env.randomize)
        on = cfg.reward.weights.get("geodesic", 0.0) != 0.0
        self.geodesic_cells = cfg.reward.geodesic_cells if on else 0

    def _max_step(self) -> float:
        """m, the farthest a robot moves in one step (holonomic: both axes at top speed)."""
        v = float(np.max(np.abs(self.robot.max_v)))
        return v * self.cfg.dt * (np.sqrt(2.0) if self.kind == "holonomic" else 1.0)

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
        """EnvParams from the config (see :func:`jaxnav.sim.params.env_params`), with the
        failure bank of ``env.scenario.failure_bank`` when one is configured."""
        arena = self.world_file.arena if self.world_file is not None else None
        params = env_params(self.cfg, arena, self.ped_track).replace(grids=self.grids)
        if self.mixture is not None:
            params = params.replace(mix=self.mixture.params())
        if self.cfg.scenario.failure_bank:
            from jaxnav.eval.failures import failure_bank

            bank = failure_bank(self.cfg.scenario.failure_bank, self.spec, self.num_agents)
            params = params.replace(failures=bank)
        return params

    def make_bank(self, key: jax.Array, params: EnvParams, size: int) -> EnvParams:
        """Params whose resets draw from ``size`` pre-generated worlds (cheap resets)."""
        keys = jax.random.split(key, size)
        bank = jax.jit(jax.vmap(lambda k: self._fresh(k, params)))(keys)
        return params.replace(bank=bank)

    def _fresh(self, key: jax.Array, params: EnvParams) -> tuple[World, Agents, Pedestrians]:
        """A world from the scenario; with ``env.agents_range`` (or a mixture entry's
        own), with its number of present robots drawn first (the generator places the
        first ``num_present`` slots, e.g. a ring of that many) and the other slots
        marked absent."""
        per_entry = self.mixture is not None and self.mixture.per_entry_agents
        if self.cfg.agents_range is None and not per_entry:
            return self._generate(key, params, self.spec)
        k_count, key = jax.random.split(key)
        if per_entry:  # the entry the mixture will draw from this key, and its range
            lo, hi = jnp.asarray(self.mixture.agents_ranges)[self.mixture.draw(key, params)]
        else:
            lo, hi = self.cfg.agents_range
        count = jax.random.randint(k_count, (), lo, hi + 1)
        params = params.replace(scenario=params.scenario.replace(num_present=count))
        world, agents, peds = self._generate(key, params, self.spec)
        present = agents.present & (jnp.arange(self.num_agents) < count)
        return world, agents.replace(present=present, done=agents.done | ~present), peds

    def generate(self, key: jax.Array, params: EnvParams) -> tuple[World, Agents, Pedestrians]:
        """A fresh world: from the bank when params carry one, else from the scenario;
        with a failure bank, one of its failed cases with probability w / (1 + w)."""
        if params.failures is not None:
            k_pick, k_case, key = jax.random.split(key, 3)
            w = params.scenario.failure_weight
            case = _draw(k_case, params.failures)
            fresh = self.generate(key, params.replace(failures=None))
            use = jax.random.bernoulli(k_pick, w / (1.0 + w))
            return jax.tree_util.tree_map(lambda a, b: jnp.where(use, a, b), case, fresh)
        if params.bank is None:
            return self._fresh(key, params)
        return _draw(key, params.bank)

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
        offsets = beam_offsets(self.num_beams, params.lidar.fov)
        # the beams' directions in the sensor frame, rotated by each sensor's heading:
        # (N, B) each, shared by the primitives' and the map's ray casting
        co, so = jnp.cos(offsets), jnp.sin(offsets)
        heading = agents.theta + agents.lidar_offset
        ch, sh = jnp.cos(heading)[:, None], jnp.sin(heading)[:, None]
        dx, dy = ch * co - sh * so, sh * co + ch * so
        # the true distance a drifting sensor still reports within range
        reach = params.lidar.max_range / agents.range_scale

        def one(i, origin, dx, dy, reach):
            # other robots are circles, absent ones (agents_range) are not there at all
            others = (jnp.arange(n) != i) & agents.present
            mask = jnp.concatenate([world.circle_mask, others, peds.mask])
            return cast_rays_along(
                origin,
                dx,
                dy,
                world.segments,
                circles,
                reach,
                world.segment_mask,
                mask,
                world.boxes,
                world.box_mask,
            )

        ranges = jax.vmap(one)(jnp.arange(n), agents.pos, dx, dy, reach)
        if params.grids is not None:
            ranges = jnp.minimum(ranges, self._scan_grid(world, agents.pos, dx, dy, reach, params))
        # a drifting range scale (a miscalibrated sensor): the reading is scale * truth,
        # then the range limit; a beam without return still reads exactly max_range
        scale = agents.range_scale[:, None]
        limit = params.lidar.max_range
        return jnp.where(ranges < limit / scale, jnp.minimum(ranges * scale, limit), limit).astype(
            jnp.float32
        )

    def _scan_grid(self, world, pos, dx, dy, reach, params) -> jax.Array:
        """(N, B) true ranges to the world's map cells along beams (dx, dy) (N, B) from
        ``pos`` (N, 2), up to ``reach`` (N,) m (inf for a world without a map)."""
        g = jnp.maximum(world.grid, 0)
        cast = lambda o, x, y, r: cast_rays_grid(params.grids, g, o, x, y, r, self.grid_steps)
        ranges = jax.vmap(cast)(pos, dx, dy, reach)
        return jnp.where(world.grid >= 0, ranges, jnp.inf)

    def _geodesic(self, state: EnvState, before: jax.Array, after: jax.Array) -> tuple:
        """(N,) geodesic distances to the goals at ``before`` and ``after`` (N, 2), or
        () when the term is off (reward_terms then uses the straight ones)."""
        if not self.geodesic_cells:
            return ()
        at = jax.vmap(lookup, (0, None, 0, 0))
        goal = state.agents.goal
        return at(state.goal_field, state.world, goal, before), at(
            state.goal_field, state.world, goal, after
        )

    def observe(self, state: EnvState, params: EnvParams) -> tuple[jax.Array, jax.Array]:
        """(N, obs_dim) observation and (N,) edge gap to the nearest other disc."""
        a, peds = state.agents, state.peds
        n, m = self.num_agents, peds.pos.shape[0]
        vel_w = world_velocity(a.vel, a.theta, self.kind)
        tile = lambda x: jnp.broadcast_to(x[None], (n, *x.shape))
        other_pos = jnp.concatenate([tile(a.pos), tile(peds.pos)], axis=1)
        other_vel = jnp.concatenate([tile(vel_w), tile(peds.vel)], axis=1)
        other_r = jnp.concatenate([tile(a.radius), tile(peds.radius)], axis=1)
        robots = ~jnp.eye(n, dtype=bool) & a.present[None, :]  # absent robots are no one
        other_mask = jnp.concatenate([robots, jnp.broadcast_to(peds.mask[None], (n, m))], axis=1)
        other_flag = None
        if self.cfg.observation.neighbor_kind:  # pedestrians may not give way: mark them
            kinds = jnp.concatenate([jnp.full(n, ROBOT_FLAG), jnp.full(m, PEDESTRIAN_FLAG)])
            other_flag = jnp.broadcast_to(kinds[None], (n, n + m))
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
            other_flag,
        )
        if self.kind == "diff":
            vel_norm = a.vel / jnp.stack([a.max_v, jnp.broadcast_to(params.robot.max_w, (n,))], -1)
        else:
            vel_norm = a.vel / a.max_v[:, None]
        obs = build_observation(
            state.scans,
            params.lidar.min_range,
            params.lidar.max_range,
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

    def move_pedestrians(self, key: jax.Array, state: EnvState, params: EnvParams) -> Pedestrians:
        """The pedestrians one step later, by the configured motion model."""
        return self.motion.step(key, state, params, self.motion_ctx)

    # -- gymnax API ---------------------------------------------------------------
    def reset(self, key: jax.Array, params: EnvParams) -> tuple[jax.Array, EnvState]:
        """Start an episode. Returns obs (N, obs_dim) and the state."""
        k_world, k_off, k_scale, k_peds = jax.random.split(key, 4)
        world, agents, _ = self.generate(k_world, params)
        # a mixture's pedestrians come from the drawn entry's settings
        p_peds = params if params.mix is None else entry_params(params, world.entry)
        peds = self.motion.reset(k_peds, p_peds, world, agents, self.motion_ctx)
        n = self.num_agents
        agents = agents.replace(  # per-robot sensor calibration for this episode
            lidar_offset=jax.random.uniform(
                k_off,
                (n,),
                minval=params.sensors.angle_offset[0],
                maxval=params.sensors.angle_offset[1],
            ),
            range_scale=jax.random.uniform(
                k_scale,
                (n,),
                minval=params.sensors.range_scale[0],
                maxval=params.sensors.range_scale[1],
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
        if self.geodesic_cells:
            fields = jax.vmap(distance_field, (None, 0, 0, None, None))(
                world, agents.goal, agents.radius, self.geodesic_cells, params.grids
            )
            state = state.replace(goal_field=fields)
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
            norm_act, self.kind, self.actions, a.max_v, params.robot.min_v, params.robot.max_w
        )
        vel = limit_acceleration(
            a.vel, cmd, self.kind, params.dt, params.robot.max_acc_v, params.robot.max_acc_w
        )
        vel = jnp.where(active[:, None], vel, 0.0)
        p1, th1 = integrate(a.pos, a.theta, vel, self.kind, params.dt)
        peds = self.move_pedestrians(key, state, params)
        kind = swept_collision(
            a.pos,
            p1,
            a.radius,
            world,
            state.peds.pos,
            peds.pos,
            peds.radius,
            peds.mask,
            params.grids,
            a.present,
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
        diff = self.kind == "diff"
        omega = vel[:, 1] if diff else jnp.zeros_like(vel[:, 0])
        prev_omega = a.vel[:, 1] if diff else jnp.zeros_like(vel[:, 0])
        speed = vel[:, 0] if diff else jnp.zeros_like(vel[:, 0])  # forward m/s
        terms = reward_terms(
            reached,
            collided,
            norm(a.goal - a.pos),
            norm(agents.goal - agents.pos),
            omega,
            prev_omega,
            speed,
            gap,
            active,
            params.reward.proximity_threshold,
            params.reward.approach_radius,
            *self._geodesic(state, a.pos, agents.pos),
        )
        weighted = terms * params.reward.weights[None, :]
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


def _draw(key: jax.Array, bank: tuple) -> tuple:
    """One entry, uniformly, of a pytree with a leading bank axis."""
    size = jax.tree_util.tree_leaves(bank)[0].shape[0]
    i = jax.random.randint(key, (), 0, size)
    return jax.tree_util.tree_map(lambda x: x[i], bank)


__all__ = ["NavEnv", "PedestrianPolicy"]
