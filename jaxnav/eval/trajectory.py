"""What an evaluation rollout records: one :class:`Trajectories` per suite, NumPy arrays.

Shapes: E episodes (worlds), T steps, N agents, M padded pedestrians, S/C/K padded wall
segments / pillars / boxes. Units are metres, radians, seconds. Index ``t`` of a per-step
array is the step from time ``t * dt`` to ``(t + 1) * dt``; ``pos[:, 0]`` is the start.
An agent is ``active`` during a step if it had not finished (goal or collision) before it;
after it finishes it stays frozen where it stopped.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass
class Trajectories:
    """Recorded episodes of one suite (every array has the episode axis first).

    Attributes:
        dt: seconds per step.
        pos: (E, T+1, N, 2) agent centres; ``theta``: (E, T+1, N) headings.
        vel: (E, T, N, 2) world-frame velocity during each step (m/s).
        active: (E, T, N) bool, the agent was running during the step.
        lidar_min: (E, T, N) nearest clean lidar return after the step (m).
        clearance: (E, T, N) gap from the agent's disc edge to the nearest obstacle, wall,
            arena bound or other disc (robot or pedestrian) after the step (m; < 0 overlap).
        agent_gap: (E, T, N) gap to the nearest other robot or pedestrian disc (m; inf if
            none).
        ped_pos: (E, T+1, M, 2); ped_radius, ped_mask: (E, M).
        success: (E, N) bool; collision_kind: (E, N) int (``jaxnav.sim.collision.KIND_*``,
            0 none); steps: (E, N) int, steps the agent was active.
        start, goal: (E, N, 2); radius, max_v: (E, N) (m, m/s top speed).
        world: {"segments" (E,S,4), "segment_mask" (E,S), "circles" (E,C,3), "circle_mask",
            "bounds" (E,4), "boxes" (E,K,4), "box_mask"} static geometry.
        shortest: (E, N) shortest collision-free path length on the static map (m), NaN
            where unknown (filled by :mod:`jaxnav.eval.shortest_path`).
        obs: optional (E, T', N, D) observations recorded every few steps (embedding).
        episode_return: optional (E, N) summed reward of each agent's episode.
        goal_tolerance: m, an agent has arrived within this distance of its goal.
    """

    dt: float
    pos: np.ndarray
    theta: np.ndarray
    vel: np.ndarray
    active: np.ndarray
    lidar_min: np.ndarray
    clearance: np.ndarray
    agent_gap: np.ndarray
    ped_pos: np.ndarray
    ped_radius: np.ndarray
    ped_mask: np.ndarray
    success: np.ndarray
    collision_kind: np.ndarray
    steps: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    radius: np.ndarray
    max_v: np.ndarray
    world: dict[str, np.ndarray]
    shortest: np.ndarray | None = None
    obs: np.ndarray | None = None
    episode_return: np.ndarray | None = None
    goal_tolerance: float = 0.0

    @property
    def num_episodes(self) -> int:
        return int(self.pos.shape[0])

    @property
    def num_agents(self) -> int:
        return int(self.pos.shape[2])

    def episode(self, e: int) -> Trajectories:
        """Episode ``e`` alone (leading axis kept, size 1)."""
        take = lambda x: x[e : e + 1] if isinstance(x, np.ndarray) else x
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out = {
            k: ({n: take(a) for n, a in v.items()} if k == "world" else take(v))
            for k, v in fields.items()
        }
        return Trajectories(**out)
