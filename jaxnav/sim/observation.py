"""The per-agent observation vector and its named layout.

Layout (in this order; ``ObsLayout.slices`` gives each part's index range):

    lidar      F*B  ranges clipped to [min_range, max_range] and divided by max_range;
                    F stacked frames, oldest first, each B beams in beam order
                    (see ``jaxnav.sim.raycast.beam_offsets``)
    goal       3    distance to goal (m), cos and sin of its bearing in the robot frame
    velocity   2    current command over its limits: (v/max_v, omega/max_w) for
                    differential drive, body (vx, vy)/max_v for holonomic robots
    prev_action 2   the previous normalized command
    self       2    own radius (m) and top speed (m/s)
    neighbors  6*K  K nearest other discs (robots and pedestrians) by edge gap, each
                    relative position and velocity in the robot frame (m, m/s),
                    radius (m) and a presence flag (1 real, 0 padding; with
                    ``env.observation.neighbor_kind`` a pedestrian reads 2)

With ``env.observation.hide_beyond_goal`` set, the lidar part is then edited by
:func:`hide_beyond_goal` (applied by :class:`jaxnav.wrappers.HideBeyondGoal` after the
sensor wrappers, on what the robot itself would see; the deploy builder applies the same
edit).

The neighbour block is always last. Slot k (nearest first) is ``x, y, vx, vy, radius,
flag`` at ``neighbors[0] + 6k``; a slot with no disc in it (fewer than K other discs
present: absent robots of ``env.agents_range`` and padded pedestrians are no discs) is
all zeros, its flag included. The set encoders of ``network.neighbors`` read the flag
as the slot's mask (> 0.5) and take any K (see :mod:`jaxnav.networks.neighbors`).

The flag also carries what the disc is when ``env.observation.neighbor_kind`` is on:
1 for a robot (which runs the same policy and gives way), 2 for a pedestrian (which
may not). Off (the default), every real disc reads 1, as the shipped policies were
trained. Carrying the kind in the flag keeps the slot at 6 values, so every consumer
of the slots (the encoders, NumPy deploy, the ONNX graph, track dropout) stays as is.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxnav.sim.geometry import norm, to_frame

NEIGHBOR_FEATURES = 6
ROBOT_FLAG, PEDESTRIAN_FLAG = 1.0, 2.0  # the slot flag of a real disc, by kind


@dataclasses.dataclass(frozen=True)
class ObsLayout:
    """Named index ranges of the observation vector."""

    num_beams: int
    frame_stack: int
    num_neighbors: int

    @property
    def slices(self) -> dict[str, tuple[int, int]]:
        sizes = [
            ("lidar", self.num_beams * self.frame_stack),
            ("goal", 3),
            ("velocity", 2),
            ("prev_action", 2),
            ("self", 2),
            ("neighbors", NEIGHBOR_FEATURES * self.num_neighbors),
        ]
        out, start = {}, 0
        for name, size in sizes:
            out[name] = (start, start + size)
            start += size
        return out

    @property
    def size(self) -> int:
        return self.slices["neighbors"][1]


def neighbor_features(
    pos: jax.Array,
    theta: jax.Array,
    radius: jax.Array,
    vel_world: jax.Array,
    other_pos: jax.Array,
    other_vel: jax.Array,
    other_radius: jax.Array,
    other_mask: jax.Array,
    k: int,
    other_flag: jax.Array | None = None,
) -> tuple[jax.Array, jax.Array]:
    """K nearest other discs per agent, and the gap to the nearest one.

    Args:
        pos (N, 2), theta (N,), radius (N,), vel_world (N, 2): the agents.
        other_pos (N, D, 2), other_vel (N, D, 2), other_radius (N, D), other_mask (N, D):
            for each agent, every other disc (padding masked out).
        k: number of neighbours to keep.
        other_flag (N, D): the flag a real disc's slot carries (:data:`ROBOT_FLAG` or
            :data:`PEDESTRIAN_FLAG`); None: all :data:`ROBOT_FLAG`.

    Returns:
        features (N, 6k) and gap (N,) = edge distance to the nearest other disc
        (inf when there is none).
    """
    rel = other_pos - pos[:, None, :]
    gap = norm(rel) - radius[:, None] - other_radius
    gap = jnp.where(other_mask, gap, jnp.inf)
    nearest_gap = jnp.min(gap, axis=-1) if gap.shape[1] > 0 else jnp.full(pos.shape[:1], jnp.inf)
    if k == 0:
        return jnp.zeros((pos.shape[0], 0), jnp.float32), nearest_gap
    kk = min(k, gap.shape[1])
    _, idx = jax.lax.top_k(-gap, kk)  # (N, kk) nearest first
    take = lambda x: jnp.take_along_axis(x, idx[..., None] if x.ndim == 3 else idx, axis=1)
    valid = take(other_mask)
    flag = valid if other_flag is None else take(other_flag)
    rel_r = to_frame(take(rel), theta[:, None])
    vel_r = to_frame(take(other_vel) - vel_world[:, None, :], theta[:, None])
    feats = jnp.concatenate(
        [rel_r, vel_r, take(other_radius)[..., None], flag[..., None].astype(jnp.float32)],
        axis=-1,
    )
    feats = jnp.where(valid[..., None], feats, 0.0)
    if kk < k:  # fewer other discs than K: pad with invalid entries
        feats = jnp.pad(feats, ((0, 0), (0, k - kk), (0, 0)))
    return feats.reshape(pos.shape[0], k * NEIGHBOR_FEATURES), nearest_gap


def build_observation(
    scans: jax.Array,
    min_range: jax.Array,
    max_range: jax.Array,
    pos: jax.Array,
    theta: jax.Array,
    goal: jax.Array,
    vel_norm: jax.Array,
    prev_action: jax.Array,
    radius: jax.Array,
    max_v: jax.Array,
    neighbors: jax.Array,
) -> jax.Array:
    """Assemble the (N, obs_dim) float32 observation (see the module docstring).

    scans: (N, F, B) metres; vel_norm, prev_action: (N, 2); neighbors: (N, 6K).
    """
    n = pos.shape[0]
    lidar = jnp.clip(scans, min_range, max_range) / max_range
    rel = to_frame(goal - pos, theta)
    dist = norm(rel)
    bearing = jnp.arctan2(rel[:, 1], rel[:, 0])
    goal_f = jnp.stack([dist, jnp.cos(bearing), jnp.sin(bearing)], axis=-1)
    return jnp.concatenate(
        [
            lidar.reshape(n, -1),
            goal_f,
            vel_norm,
            prev_action,
            jnp.stack([radius, max_v], axis=-1),
            neighbors,
        ],
        axis=-1,
    ).astype(jnp.float32)


def hide_beyond_goal(
    obs: jax.Array, layout: ObsLayout, beam_angles: jax.Array, cone: float, max_range: jax.Array
) -> jax.Array:
    """The observation with the lidar returns beyond the goal hidden.

    Each beam within ``cone`` rad of the goal bearing (both read from ``obs`` itself:
    what the robot sensed) that reads farther than the goal distance plus the robot's
    own radius reads max range instead, in every stacked frame. Nothing beyond the goal
    can be hit on the way to it; the shipped multi-robot policy stood still in front of
    goals that lay toward such a return (benchmarks/RESULTS.md, round 10). Invalid
    readings (NaN) are kept.

    Args:
        obs: (N, D) observations in ``layout``.
        beam_angles: (B,) rad, the beams' directions in the robot frame.
        cone: half-angle (rad), in (0, pi].
        max_range: the lidar's range limit (m), which the lidar part is divided by.

    Returns:
        (N, D).
    """
    lo, hi = layout.slices["lidar"]
    g, r = layout.slices["goal"][0], layout.slices["self"][0]
    n = obs.shape[0]
    # |beam - bearing| < cone, from the goal's (cos, sin) as the observation has them
    toward = (
        jnp.cos(beam_angles)[None] * obs[:, g + 1 : g + 2]
        + jnp.sin(beam_angles)[None] * obs[:, g + 2 : g + 3]
    ) > jnp.cos(cone)  # (N, B)
    lidar = obs[:, lo:hi].reshape(n, layout.frame_stack, layout.num_beams)
    beyond = lidar * max_range > (obs[:, g] + obs[:, r])[:, None, None]
    lidar = jnp.where(toward[:, None] & beyond, 1.0, lidar)
    return obs.at[:, lo:hi].set(lidar.reshape(n, -1))
