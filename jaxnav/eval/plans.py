"""Global plans for evaluation: each robot's shortest path on its world's static map,
made before the episode runs, for a controller that follows a route
(:mod:`jaxnav.deploy.route`, ``python -m jaxnav.eval ... route=astar``).

The planner is the one the path metrics use (:mod:`jaxnav.eval.shortest_path`: Dijkstra
on a 5 cm grid, pulled taut), with the obstacles inflated by the robot's radius plus
the route's ``inflate`` margin, as a costmap's inflation keeps a planned path off the
walls. Pedestrians and the other robots are not on the map: the local planner (the
policy) avoids them. Where no path keeps the margin (a door narrower than the robot
plus twice the margin), the plan keeps the radius alone; where there is none at all,
the plan is the straight line to the goal (the carrot then lies on the goal's bearing,
as without a plan; a controller that turns in place still does).
"""

from __future__ import annotations

import jax
import numpy as np

from jaxnav.deploy.route import RouteSpec, densify
from jaxnav.eval.rollout import static_world
from jaxnav.wrappers import innermost_state

RESOLUTION = 0.05  # m, the planner's grid


def initial_worlds(env, params, keys: jax.Array):
    """The bare (World, Agents) each episode key resets to (as
    :func:`jaxnav.eval.rollout.make_rollout` resets them), on the host."""

    def one(key):
        k_reset, _ = jax.random.split(key)
        _, state = env.reset(k_reset, params)
        sim = innermost_state(state)
        return sim.world, sim.agents

    return jax.device_get(jax.jit(jax.vmap(one))(keys))


def plan_path(
    world: dict[str, np.ndarray],
    start,
    goal,
    radius: float,
    spec: RouteSpec,
    fields: dict | None = None,
):
    """(K, 2) the polyline (m) a robot of ``radius`` (m) plans from ``start`` to ``goal``
    on one world's static map (see the module docstring). ``fields``: a cache of that
    world's clearance fields by inflation, shared by its robots."""
    from jaxnav.eval.shortest_path import clearance_field, shortest_path_length

    fields = {} if fields is None else fields
    for inflate in dict.fromkeys((radius + spec.inflate, radius)):
        if inflate not in fields:
            fields[inflate] = clearance_field(world, RESOLUTION, inflate=inflate)
        field, origin = fields[inflate]
        # a start the margin crowds (robots start 0.2 m off obstacles) joins the plan
        # at the nearest free cell
        snap = inflate - radius + 2 * RESOLUTION
        _, path = shortest_path_length(
            field < 0.0, origin, RESOLUTION, start, goal, snap, clearance=field
        )
        if path is not None:
            return path
    return np.stack([np.asarray(start, float), np.asarray(goal, float)])


def plan_routes(env, params, keys: jax.Array, spec: RouteSpec) -> tuple[np.ndarray, np.ndarray]:
    """Every robot's plan in the episodes of ``keys`` (E, 2).

    Returns:
        ``(points, valid)``: (E, N, P, 2) float32 plan points at most ``spec.spacing`` m apart,
        start to goal, padded with the goal; (E, N, P) bool, the real ones.
    """
    world, agents = initial_worlds(env, params, keys)
    maps = static_world(world, params.grids)
    e_count, n_count = np.shape(agents.pos)[:2]
    plans: dict[tuple[int, int], np.ndarray] = {}
    for e in range(e_count):
        one, fields = {k: v[e] for k, v in maps.items()}, {}
        for n in range(n_count):
            start, goal = np.asarray(agents.pos[e, n]), np.asarray(agents.goal[e, n])
            path = plan_path(one, start, goal, float(agents.radius[e, n]), spec, fields)
            plans[(e, n)] = densify(path, spec.spacing)
    p = max(len(v) for v in plans.values())
    points = np.zeros((e_count, n_count, p, 2), np.float32)
    valid = np.zeros((e_count, n_count, p), bool)
    for (e, n), pts in plans.items():
        points[e, n, : len(pts)], valid[e, n, : len(pts)] = pts, True
        points[e, n, len(pts) :] = pts[-1]
    return points, valid
