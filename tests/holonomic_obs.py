"""Hand-placed holonomic observations and edited copies of the shipped multi-robot
policy, shared by the deploy-time section tests (velocity filter, open space)."""

from __future__ import annotations

import copy
import math

import numpy as np

from jaxnav.sim.observation import ObsLayout

B, K = 8, 2  # beams, neighbour slots
LAYOUT = ObsLayout(B, 1, K)
SLICES = LAYOUT.slices
ANGLES = (-math.pi + 2 * math.pi / B * np.arange(B)).astype(np.float32)  # index 4 ahead
MAX_RANGE = 4.0


def hand_obs(goal=None, radius=0.3, max_v=1.0, vel=(0.0, 0.0), returns=(), discs=()):
    """One observation of :data:`LAYOUT`: the goal at ``goal`` (m, robot frame; None
    leaves the goal part zero), ``returns`` {beam: metres}, ``discs`` [(x, y, vx, vy, r)]
    with world velocities (the slot stores them relative to ``vel``, as the simulator
    does)."""
    o = np.zeros(LAYOUT.size, np.float32)
    lidar = np.ones(B, np.float32)
    for beam, metres in dict(returns).items():
        lidar[beam] = metres / MAX_RANGE
    o[slice(*SLICES["lidar"])] = lidar
    if goal is not None:
        d = math.hypot(*goal)
        o[SLICES["goal"][0] : SLICES["goal"][1]] = (d, goal[0] / d, goal[1] / d)
    o[slice(*SLICES["velocity"])] = np.asarray(vel) / max_v
    o[SLICES["self"][0] : SLICES["self"][1]] = (radius, max_v)
    for k, (x, y, vx, vy, r) in enumerate(discs):
        at = SLICES["neighbors"][0] + 6 * k
        o[at : at + 6] = (x, y, vx - vel[0], vy - vel[1], r, 1.0)
    return o


def shipped_policy(meta_edit):
    """The shipped multi-robot policy with its policy.json edited by ``meta_edit``."""
    from jaxnav.deploy import load_policy
    from jaxnav.deploy.policy import Policy

    pol = load_policy("multirobot-anyn")
    meta = copy.deepcopy(pol.meta)
    meta_edit(meta)
    return Policy(dict(pol.w), meta, pol.source)
