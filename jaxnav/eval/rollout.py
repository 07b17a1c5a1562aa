"""Batched evaluation rollouts: one jitted, vmapped scan over worlds per suite.

Evaluation runs the env exactly as configured (the whole wrapper stack: safety shield,
latency, sensor noise, domain randomization) without autoreset: each world plays one
episode of ``max_steps`` steps. The same rollout feeds ``python -m jaxnav.eval`` (full
trajectories) and the training loop's periodic evaluation (a few rates), so the two
never disagree.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.config import ConfigError, EnvConfig
from jaxnav.eval.controller import Controller
from jaxnav.eval.trajectory import Trajectories
from jaxnav.sim.collision import KIND_NAMES
from jaxnav.sim.dynamics import world_velocity
from jaxnav.sim.geometry import box_distance, norm, point_segment_distance
from jaxnav.sim.grid import cells_to_boxes, grid_nearest, map_cells
from jaxnav.sim.types import Agents, EnvParams, Pedestrians, World
from jaxnav.wrappers import innermost_state

# Held-out evaluation worlds come from this key stream, never used for training worlds.
EVAL_KEY_OFFSET = 1_000_003


def eval_key(seed: int) -> jax.Array:
    """The root key of held-out evaluation for a training seed."""
    return jax.random.PRNGKey(EVAL_KEY_OFFSET + seed)


def eval_env(cfg: EnvConfig, pedestrian_policy=None):
    """The evaluation env for ``cfg``: the configured wrapper stack, no autoreset, worlds
    generated afresh (never from a training or failure bank). Returns (env, params)."""
    import dataclasses

    import jaxnav

    cfg = dataclasses.replace(
        cfg,
        autoreset=False,
        scenario=dataclasses.replace(cfg.scenario, bank_size=0, failure_bank=""),
    )
    return jaxnav.make_env(cfg, pedestrian_policy=pedestrian_policy)


def world_params(state: Any, params: EnvParams) -> EnvParams:
    """The params a world runs with: those domain randomization drew at reset, if any."""
    while hasattr(state, "inner"):
        if hasattr(state, "params"):
            return state.params
        state = state.inner
    return params


def clearances(
    world: World, agents: Agents, peds: Pedestrians, grids: Any = None
) -> tuple[jax.Array, jax.Array]:
    """(N,) gap from each agent's disc edge to the nearest obstacle, bound or other disc,
    and (N,) gap to the nearest other disc (robot or pedestrian; inf if none). Metres.
    With ``grids`` a map world's blocked cells count (exact up to
    :data:`jaxnav.scenarios.map_world.CLEARANCE_EXACT`, a lower bound beyond)."""
    p, r = agents.pos, agents.radius
    inf = jnp.inf
    seg = point_segment_distance(
        p[:, None], world.segments[None, :, :2], world.segments[None, :, 2:]
    )
    seg = jnp.where(world.segment_mask[None], seg, inf)
    circ = norm(p[:, None] - world.circles[None, :, :2]) - world.circles[None, :, 2]
    circ = jnp.where(world.circle_mask[None], circ, inf)
    box = box_distance(p[:, None], world.boxes[None])
    box = jnp.where(world.box_mask[None], box, inf)
    b = world.bounds
    bound = jnp.minimum(
        jnp.minimum(p[:, 0] - b[0], b[2] - p[:, 0]), jnp.minimum(p[:, 1] - b[1], b[3] - p[:, 1])
    )
    static = jnp.minimum(
        jnp.min(jnp.concatenate([seg, circ, box], axis=1), axis=1, initial=inf), bound
    )
    if grids is not None:
        on_map, _ = grid_nearest(grids, jnp.maximum(world.grid, 0), p)
        static = jnp.minimum(static, jnp.where(world.grid >= 0, on_map, inf))
    n = p.shape[0]
    pair = norm(p[:, None] - p[None]) - r[:, None] - r[None]
    pair = jnp.where(jnp.eye(n, dtype=bool) | ~agents.present[None], inf, pair)  # absent: no one
    ped = norm(p[:, None] - peds.pos[None]) - r[:, None] - peds.radius[None]
    ped = jnp.where(peds.mask[None], ped, inf)
    gap = jnp.min(jnp.concatenate([pair, ped], axis=1), axis=1, initial=inf)
    return jnp.minimum(static - r, gap), gap


def make_rollout(
    env,
    params: EnvParams,
    controller: Controller,
    max_steps: int,
    obs_every: int = 0,
    trajectories: bool = True,
    states: bool = False,
    plans: bool = False,
) -> Callable[..., dict]:
    """``run(keys (E, 2)) -> record`` playing one episode per key (jit it).

    ``env`` is an evaluation env (:func:`eval_env`); ``controller`` sees the wrapped
    observation, the bare state and the world's params. ``obs_every`` > 0 also records
    the observation every that many steps (for embeddings). The record holds the arrays
    of :class:`~jaxnav.eval.trajectory.Trajectories` (as jax arrays) plus ``return``
    (E, N) and ``initial`` (the bare world, agents and pedestrians at reset).
    ``trajectories=False`` keeps only the outcome (what :func:`summary` reads);
    ``states=True`` adds ``state_before`` / ``obs_before``, the bare state and the
    observation at the start of every step (for the vulnerability probe; heavy).
    ``plans=True``: ``controller`` is ``make(plan) -> Controller`` and ``run`` takes
    ``(keys, plan)``, each episode's plan (a pytree with leading axis E;
    :func:`jaxnav.eval.plans.plan_routes`) given to ``make`` for that episode.
    """
    bare = env.unwrapped

    def episode(key, plan=None):
        act = controller(plan) if plans else controller
        k_reset, k_run = jax.random.split(key)
        obs, state = env.reset(k_reset, params)
        sim0 = innermost_state(state)

        def body(carry, k):
            obs, state, ret = carry
            k_act, k_step = jax.random.split(k)
            sim = innermost_state(state)
            action = act(k_act, obs, sim, world_params(state, params))
            obs2, state2, r, _, _, info = env.step(k_step, state, action, params)
            ret = ret + jnp.where(info["active"], r, 0.0)
            if not trajectories:
                return (obs2, state2, ret), {"active": info["active"]}
            s2 = innermost_state(state2)
            a = s2.agents
            clear, gap = clearances(s2.world, a, s2.peds, params.grids)
            out = {
                "pos": a.pos,
                "theta": a.theta,
                # the velocity the step executed (a finished agent stands still)
                "vel": jnp.where(
                    info["active"][:, None], world_velocity(a.vel, a.theta, bare.kind), 0.0
                ),
                "active": info["active"],
                "lidar_min": jnp.min(s2.scans[:, -1], axis=-1),
                "clearance": clear,
                "agent_gap": gap,
                "ped_pos": s2.peds.pos,
            }
            if obs_every:
                out["obs"] = obs
            if states:
                out["state_before"], out["obs_before"] = sim, obs
            return (obs2, state2, ret), out

        n = bare.num_agents
        (_, state, ret), steps = jax.lax.scan(
            body, (obs, state, jnp.zeros((n,))), jax.random.split(k_run, max_steps)
        )
        if obs_every:
            steps["obs"] = steps["obs"][::obs_every]
        final = innermost_state(state).agents
        a0 = sim0.agents
        return {
            **steps,
            "pos0": a0.pos,
            "theta0": a0.theta,
            "ped_pos0": sim0.peds.pos,
            "success": final.success,
            "collision_kind": final.collision,
            "present": final.present,
            "steps": jnp.sum(steps["active"], axis=0),
            "return": ret,
            "initial": (sim0.world, a0, sim0.peds),
        }

    return jax.vmap(episode)


def summary(record: dict, dt: float) -> dict:
    """The periodic-evaluation rates of a rollout record (jittable): per-agent
    ``success``, ``collision``, ``timeout`` (they sum to 1), ``return`` (mean episode
    return), ``time_to_goal`` (mean seconds, successful agents), ``collision/<kind>``,
    over the robots present (``env.agents_range``: absent slots are no agents)."""
    success = record["success"].astype(jnp.float32)
    kind = record["collision_kind"]
    collision = (kind > 0).astype(jnp.float32)
    present = record["present"].astype(jnp.float32) if "present" in record else None
    mean = jnp.mean if present is None else lambda x: jnp.sum(x * present) / jnp.sum(present)
    out = {
        "success": mean(success),
        "collision": mean(collision),
        "timeout": mean(1.0 - success - collision),
        "return": mean(record["return"]),
        "time_to_goal": jnp.sum(record["steps"] * success)
        / jnp.maximum(jnp.sum(success), 1.0)
        * dt,
    }
    for k, name in enumerate(KIND_NAMES[1:], start=1):
        out[f"collision/{name}"] = mean((kind == k).astype(jnp.float32))
    return out


def to_trajectories(
    record: dict, dt: float, goal_tolerance: float = 0.0, grids: Any = None
) -> Trajectories:
    """A host-side :class:`Trajectories` from a rollout record (time axis moved after
    the episode axis, the start prepended to positions). A map world's blocked cells
    (``grids``) join its boxes, merged (:func:`jaxnav.sim.grid.cells_to_boxes`), so
    reference paths and pictures see them as any box."""
    r = jax.device_get(record)
    world, agents, peds = r["initial"]
    cat = lambda first, rest: np.concatenate([np.asarray(first)[:, None], np.asarray(rest)], 1)
    return Trajectories(
        dt=float(dt),
        pos=cat(r["pos0"], r["pos"]),
        theta=cat(r["theta0"], r["theta"]),
        vel=np.asarray(r["vel"]),
        active=np.asarray(r["active"]),
        lidar_min=np.asarray(r["lidar_min"]),
        clearance=np.asarray(r["clearance"]),
        agent_gap=np.asarray(r["agent_gap"]),
        ped_pos=cat(r["ped_pos0"], r["ped_pos"]),
        ped_radius=np.asarray(peds.radius),
        ped_mask=np.asarray(peds.mask),
        success=np.asarray(r["success"]),
        collision_kind=np.asarray(r["collision_kind"]),
        steps=np.asarray(r["steps"]),
        start=np.asarray(agents.pos),
        goal=np.asarray(agents.goal),
        radius=np.asarray(agents.radius),
        max_v=np.asarray(agents.max_v),
        world=static_world(world, grids),
        obs=np.asarray(r["obs"]) if "obs" in r else None,
        episode_return=np.asarray(r["return"]),
        goal_tolerance=float(goal_tolerance),
    )


def static_world(world: World, grids: Any = None) -> dict[str, np.ndarray]:
    """The static map of a batch of worlds (host arrays, leading axis E) as
    :class:`~jaxnav.eval.trajectory.Trajectories` holds it: segments, circles, bounds and
    boxes, a map world's blocked cells (``grids``) merged into its boxes."""
    world = jax.device_get(world)
    boxes, box_mask = np.asarray(world.boxes), np.asarray(world.box_mask)
    if grids is not None:
        boxes, box_mask = _with_map_boxes(boxes, box_mask, np.asarray(world.grid), grids)
    return {
        "segments": np.asarray(world.segments),
        "segment_mask": np.asarray(world.segment_mask),
        "circles": np.asarray(world.circles),
        "circle_mask": np.asarray(world.circle_mask),
        "bounds": np.asarray(world.bounds),
        "boxes": boxes,
        "box_mask": box_mask,
    }


def _with_map_boxes(boxes, box_mask, grid, grids) -> tuple[np.ndarray, np.ndarray]:
    """(E, K', 4) boxes and (E, K') mask with each episode's map cells appended."""
    per_map = {}
    for g in np.unique(grid[grid >= 0]):
        res = float(grids.resolution[g])
        cells = map_cells(grids, int(g))
        per_map[int(g)] = cells_to_boxes(cells, res, np.asarray(grids.origin[g]))
    extra = max((len(b) for b in per_map.values()), default=0)
    e, k = box_mask.shape
    out = np.zeros((e, k + extra, 4), np.float32)
    mask = np.zeros((e, k + extra), bool)
    out[:, :k], mask[:, :k] = boxes, box_mask
    for i, g in enumerate(grid):
        if g >= 0:
            b = per_map[int(g)]
            out[i, k : k + len(b)], mask[i, k : k + len(b)] = b, True
    return out, mask


def check_observation(env, obs_size: int | None, what: str) -> None:
    """A one-line error when a policy's observation cannot be built in ``env``."""
    if obs_size is not None and env.obs_size != obs_size:
        raise ConfigError(
            "suite",
            f"{what}: the policy expects {obs_size} observation values, the suite's env "
            f"builds {env.obs_size} (lidar beams, frame stack and neighbours must match)",
        )
