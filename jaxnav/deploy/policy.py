"""NumPy inference of an exported policy (``policy.npz`` + ``policy.json``)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

SUPPORTED_FORMATS = (1,)

_ACT = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "silu": lambda x: x / (1.0 + np.exp(-x)),
}


class PolicyFileError(ValueError):
    """A policy file that cannot be trusted or understood."""


def weights_sha256(arrays: dict[str, np.ndarray]) -> str:
    """sha256 over the arrays' names, dtypes, shapes and bytes, in sorted name order
    (written into policy.json by jaxnav.export, checked by load_policy)."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class Policy:
    """A deterministic policy: ``act(obs)`` for obs (obs_dim,) or (B, obs_dim)."""

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict):
        self.w = arrays
        self.meta = meta
        self.obs_dim = int(meta["observation"]["size"])
        self.discrete = meta["action"]["type"] == "discrete"
        self.action_dim = 1 if self.discrete else 2
        net = meta["network"]
        self._act = _ACT[net["activation"]]
        self._hidden = len(net["hidden"])
        self._conv = net["lidar_encoder"] == "conv"
        self._kernel = int(net["conv_kernel"])
        self._nconv = len(net["conv_channels"]) if self._conv else 0
        clip = meta["observation"]["normalization"]
        self._clip, self._eps = float(clip["clip"]), float(clip["eps"])

    def _dense(self, x, name):
        return x @ self.w[f"actor/{name}/kernel"] + self.w[f"actor/{name}/bias"]

    def _encode(self, x):
        if self._conv:
            sl = self.meta["observation"]["slices"]["lidar"]
            frames = int(self.meta["observation"]["frame_stack"])
            beams = int(self.meta["observation"]["num_beams"])
            h = x[:, sl[0] : sl[1]].reshape(-1, frames, beams).transpose(0, 2, 1)
            pad = self._kernel // 2
            for i in range(self._nconv):
                k = self.w[f"actor/Encoder_0/Conv_{i}/kernel"]  # (kernel, in, out)
                hp = np.concatenate([h[:, beams - pad :], h, h[:, :pad]], axis=1)
                windows = np.stack([hp[:, j : j + beams] for j in range(self._kernel)], axis=2)
                h = self._act(
                    np.einsum("bwki,kio->bwo", windows, k)
                    + self.w[f"actor/Encoder_0/Conv_{i}/bias"]
                )
            x = np.concatenate([h.reshape(h.shape[0], -1), x[:, : sl[0]], x[:, sl[1] :]], axis=1)
        for i in range(self._hidden):
            x = self._act(self._dense(x, f"Encoder_0/Dense_{i}"))
        return x

    def raw_action(self, obs: np.ndarray) -> np.ndarray:
        """Normalized action: (B, 2) in [-1, 1], or (B,) discrete indices."""
        obs = np.asarray(obs, np.float32)
        single = obs.ndim == 1
        x = obs[None] if single else obs
        if x.shape[-1] != self.obs_dim:
            raise ValueError(
                f"observation has {x.shape[-1]} values, the policy expects "
                f"{self.obs_dim} (see policy.json observation.slices)"
            )
        x = np.clip(
            (x - self.w["obs_mean"]) / np.sqrt(self.w["obs_var"] + self._eps),
            -self._clip,
            self._clip,
        )
        out = self._dense(self._encode(x), "Dense_0")
        kind = self.meta["network"]["policy"]
        if kind == "categorical":
            a = np.argmax(out, axis=-1)
        elif kind == "tanh_gaussian":
            a = np.tanh(out)
        else:
            a = np.clip(out, -1.0, 1.0)
        return a[0] if single else a

    act = raw_action

    def command(self, obs: np.ndarray) -> np.ndarray:
        """Physical command(s) for observation(s): (v m/s, omega rad/s) for differential
        drive or body (vx, vy) m/s for holonomic robots; (2,) or (B, 2)."""
        a = self.raw_action(obs)
        if self.discrete:
            table = np.asarray(self.meta["action"]["table"], np.float32)
            a = table[a]
        robot = self.meta["robot"]
        max_v, min_v, max_w = robot["max_v"][1], robot["min_v"], robot["max_w"]
        a = np.asarray(a, np.float32)
        if self.meta["action"]["kinematics"] == "diff":
            if self.discrete:
                v = np.clip(a[..., 0] * max_v, min_v, max_v)
            else:
                v = min_v + 0.5 * (a[..., 0] + 1.0) * (max_v - min_v)
            return np.stack([v, a[..., 1] * max_w], axis=-1)
        vel = a * max_v
        n = np.linalg.norm(vel, axis=-1, keepdims=True)
        return vel * np.minimum(1.0, max_v / np.maximum(n, 1e-12))


def load_policy(path: str | Path) -> Policy:
    """Load ``policy.npz`` (and the ``policy.json`` beside it), verifying the sha256."""
    path = Path(path)
    meta_path = path.with_suffix(".json")
    try:
        meta = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise PolicyFileError(
            f"{meta_path}: missing (exported policies are an .npz and a .json side by side)"
        ) from None
    if meta.get("format_version") not in SUPPORTED_FORMATS:
        raise PolicyFileError(
            f"{meta_path}: format_version {meta.get('format_version')!r} "
            f"is not supported (supported: {SUPPORTED_FORMATS})"
        )
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    if weights_sha256(arrays) != meta.get("sha256"):
        raise PolicyFileError(
            f"{path}: weights do not match the sha256 in {meta_path.name} "
            "(file modified or mismatched pair)"
        )
    return Policy(arrays, meta)
