"""NumPy forward pass of the set encoders of the neighbour slots (``network.neighbors``
deepsets or attention), the same computation as :mod:`jaxnav.networks.neighbors`.

Slots are (B, K, 6) ``(x, y, vx, vy, radius, flag)`` for any K (0 included), the slot
a real disc when ``flag > 0.5`` (1 a robot, 2 a pedestrian; 0 padding); weights
are read as ``actor/encoder/neighbors/<layer>/{kernel,bias}``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

NEIGHBOR_FEATURES = 6  # jaxnav.sim.observation.NEIGHBOR_FEATURES (deploy imports no JAX)
ROBOT_FLAG, PEDESTRIAN_FLAG = 1.0, 2.0  # jaxnav.sim.observation's slot flags
SET_ENCODERS = ("deepsets", "attention")
POOLS = ("sum", "mean", "max")
_NEG = np.float32(-1e9)


def neighbor_layers(kind: str, num_hidden: int) -> list[str]:
    """The layer names of a set encoder with ``num_hidden`` phi layers."""
    layers = [f"encoder/neighbors/phi_{i}" for i in range(num_hidden)]
    if kind == "attention":
        layers += ["encoder/neighbors/score_0", "encoder/neighbors/score_out"]
    return layers


def encode_neighbors(
    slots: np.ndarray,
    w: dict[str, np.ndarray],
    kind: str,
    num_hidden: int,
    pool: str,
    act: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """(B, K, 6) slots -> (B, H) features (H: the last phi width)."""
    dense = lambda x, name: x @ w[f"actor/{name}/kernel"] + w[f"actor/{name}/bias"]
    valid = slots[..., NEIGHBOR_FEATURES - 1] > 0.5  # (B, K)
    m = valid[..., None].astype(np.float32)
    e = slots
    for i in range(num_hidden):
        e = act(dense(e, f"encoder/neighbors/phi_{i}"))
    total = np.sum(e * m, axis=1)
    count = np.maximum(np.sum(m, axis=1), 1.0)
    if kind == "deepsets":
        if pool == "sum":
            return total
        if pool == "mean":
            return total / count
        best = np.max(np.where(valid[..., None], e, _NEG), axis=1, initial=_NEG)
        return np.where(np.any(valid, axis=1)[:, None], best, 0.0).astype(np.float32)
    mean = np.broadcast_to((total / count)[:, None, :], e.shape)
    z = act(dense(np.concatenate([e, mean], axis=-1), "encoder/neighbors/score_0"))
    s = dense(z, "encoder/neighbors/score_out")[..., 0]  # (B, K)
    s = np.where(valid, s, _NEG)
    top = np.max(s, axis=1, keepdims=True, initial=_NEG)
    ex = np.exp(s - top) * m[..., 0]
    wts = ex / np.maximum(np.sum(ex, axis=1, keepdims=True), 1e-12)
    return np.sum(wts[..., None] * e, axis=1).astype(np.float32)


def neighbor_slots(
    pose_xy_yaw: tuple[float, float, float],
    velocity_world: tuple[float, float],
    radius: float,
    others: np.ndarray,
    k: int,
    neighbor_kind: bool = False,
) -> np.ndarray:
    """The observation's neighbour block (K, 6) from tracked discs, as the simulator
    builds it (:func:`jaxnav.sim.observation.neighbor_features`).

    Args:
        pose_xy_yaw: the robot's pose (m, m, rad) in the frame of ``others``.
        velocity_world: the robot's velocity (m/s) in that frame.
        radius: the robot's radius (m).
        others: (M, 5) other robots or people: x, y, vx, vy (m, m/s, that frame), radius
            (m), not the robot itself (it would take slot 0); or (M, 6) with a 6th
            column 1 for a person (a tracker's class label) and 0 for a robot; M may be 0.
        k: the number of slots.
        neighbor_kind: whether the policy tells people from robots (policy.json
            ``observation.neighbor_kind``): a person's flag is then 2. Without it every
            disc reads 1, as that policy was trained.

    Returns:
        (k, 6): the k nearest by edge gap, nearest first, each ``x, y, vx, vy, radius,
        flag`` with position and velocity relative to the robot in its own frame;
        unused slots are all zeros.
    """
    others = np.asarray(others, np.float64)
    cols = others.shape[-1] if others.ndim == 2 else 5
    if cols not in (5, 6):
        raise ValueError(
            f"others has {cols} columns: give x, y, vx, vy, radius and optionally is_person"
        )
    others = others.reshape(-1, cols)
    person = others[:, 5] > 0.5 if cols == 6 else np.zeros(len(others), bool)
    x, y, yaw = pose_xy_yaw
    rel = others[:, :2] - (x, y)
    vel = others[:, 2:4] - np.asarray(velocity_world, np.float64)
    gap = np.hypot(rel[:, 0], rel[:, 1]) - radius - others[:, 4]
    order = np.argsort(gap, kind="stable")[:k]
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s], [-s, c]])  # world -> robot frame
    out = np.zeros((k, NEIGHBOR_FEATURES), np.float32)
    n = order.size
    out[:n, 0:2] = rel[order] @ rot.T
    out[:n, 2:4] = vel[order] @ rot.T
    out[:n, 4] = others[order, 4]
    out[:n, 5] = np.where(person[order] & neighbor_kind, PEDESTRIAN_FLAG, ROBOT_FLAG)
    return out
