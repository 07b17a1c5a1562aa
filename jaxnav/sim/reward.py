"""Reward: named terms times configured weights.

Each term is a raw per-agent quantity; the reward is ``sum_k weight_k * term_k``. The
weighted contribution of every term is reported in ``info["reward_terms"][name]`` so it
can be logged as ``reward/<name>``. Agents that were already done get 0 on every term.

Terms (units):
    goal            1 on the step the agent reaches its goal
    collision       1 on the step the agent collides
    progress        distance to goal before minus after the step (m)
    distance        distance to goal after the step (m)
    angular         |omega| (rad/s; 0 for holonomic robots)
    angular_excess  |omega| where |omega| > 0.7 rad/s, else 0 (Long et al. 2018)
    angular_change  |omega - omega before the step| (rad/s; 0 for holonomic robots) of
                    the executed turn rate: a smoothness term against weaving (at most
                    max_acc_w * dt, as the acceleration limit caps the change)
    centripetal     |v * omega| (m/s^2; 0 for holonomic robots) of the executed command:
                    the sideways acceleration of driving an arc. Turning in place and
                    driving straight cost nothing, so it favours turn-then-drive over
                    the wide arcs that lengthen paths and count as sharp turns
    proximity       (threshold - gap) / 2 where gap < threshold, else 0 (m); gap is the
                    distance between disc edges to the nearest other robot or pedestrian
                    (CADRL: -0.1 + gap/2 below 0.2 m is weight -1 at threshold 0.2)
    step            1 on every step (a time penalty with a negative weight)
    approach        progress made inside ``approach_radius`` of the goal (m):
                    min(d before, r) - min(d after, r). A second, goal-centred potential
                    (potential-based shaping keeps the optimal policy) that pulls over
                    the last metres, aimed at robots dithering beside their goals
                    (benchmarks/RESULTS.md round 6; round 7: it did not cut those
                    stalls for multirobot-anyn)
    geodesic        progress along the shortest collision-free way to the goal (m):
                    geodesic distance before minus after the step, from a distance
                    field per robot (:mod:`jaxnav.sim.geodesic`, ``geodesic_cells``);
                    the straight-line progress where the field cuts the robot off.
                    Unlike ``progress`` it has no local minima behind walls
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

TERMS = (
    "goal",
    "collision",
    "progress",
    "distance",
    "angular",
    "angular_excess",
    "angular_change",
    "centripetal",
    "proximity",
    "step",
    "approach",
    "geodesic",
)
ANGULAR_EXCESS_THRESHOLD = 0.7  # rad/s

REWARD_PRESETS: dict[str, dict[str, float]] = {
    "turtlebot3": {"goal": 50.0, "collision": -100.0, "distance": -0.05, "angular": -0.01},
    "progress": {"goal": 10.0, "collision": -5.0, "progress": 0.5},
    "cadrl": {"goal": 1.0, "collision": -0.25, "proximity": -1.0},
    "long2018": {"goal": 15.0, "collision": -15.0, "progress": 2.5, "angular_excess": -0.1},
}


def preset_weights(preset: str, overrides: dict[str, float] | None = None) -> np.ndarray:
    """(T,) float32 weights of a preset, with per-term overrides."""
    w = dict(REWARD_PRESETS[preset])
    w.update(overrides or {})
    return np.array([w.get(t, 0.0) for t in TERMS], np.float32)


def reward_terms(
    reached: jax.Array,
    collided: jax.Array,
    prev_dist: jax.Array,
    dist: jax.Array,
    omega: jax.Array,
    prev_omega: jax.Array,
    speed: jax.Array,
    gap: jax.Array,
    active: jax.Array,
    proximity_threshold: jax.Array,
    approach_radius: jax.Array,
    prev_geo: jax.Array | None = None,
    geo: jax.Array | None = None,
) -> jax.Array:
    """Raw terms (N, T) in TERMS order; all inputs (N,), zeroed where not ``active``.
    ``prev_geo``, ``geo``: geodesic distances to the goal (m, ``inf`` where cut off;
    default: the straight ones)."""
    if prev_geo is None or geo is None:
        prev_geo, geo = prev_dist, dist
    cut_off = ~(jnp.isfinite(prev_geo) & jnp.isfinite(geo))
    aw = jnp.abs(omega)
    terms = jnp.stack(
        [
            reached.astype(jnp.float32),
            collided.astype(jnp.float32),
            prev_dist - dist,
            dist,
            aw,
            jnp.where(aw > ANGULAR_EXCESS_THRESHOLD, aw, 0.0),
            jnp.abs(omega - prev_omega),
            jnp.abs(speed * omega),
            0.5 * jnp.maximum(proximity_threshold - gap, 0.0),
            jnp.ones_like(dist),
            jnp.minimum(prev_dist, approach_radius) - jnp.minimum(dist, approach_radius),
            jnp.where(cut_off, prev_dist - dist, prev_geo - geo),
        ],
        axis=-1,
    )
    return jnp.where(active[:, None], terms, 0.0)
