"""NumPy inference of an exported policy (``policy.npz`` + ``policy.json``).

Weight names (format 2) follow the explicit layer names of :mod:`jaxnav.networks`:
``actor/encoder/conv_{i}/*``, ``actor/encoder/hidden_{i}/*`` and the action head
(``actor/mean/*`` or ``actor/logits/*``, see :data:`HEADS`). Format 1 files carry flax's
automatic names (``actor/Encoder_0/Dense_{i}/*``, ``actor/Dense_0/*``, ...); they load
with their weights renamed to the format-2 names.

A policy whose ``network.neighbors`` is a set encoder (``deepsets``, ``attention``; see
:mod:`jaxnav.deploy.neighbors`) takes any number K' of neighbour slots: an observation
of ``slices.neighbors[0] + 6 K'`` values. Files without ``network.neighbors`` are flat.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np

from jaxnav.deploy import goal_frame
from jaxnav.deploy.neighbors import (
    NEIGHBOR_FEATURES,
    POOLS,
    SET_ENCODERS,
    encode_neighbors,
    neighbor_layers,
)
from jaxnav.deploy.open_space import OpenSpaceSpec, open_space, pursue, pursuit_unsupported
from jaxnav.deploy.route import RouteSpec
from jaxnav.deploy.velocity_filter import FilterSpec, filter_velocity, supports

SUPPORTED_FORMATS = (1, 2)  # jaxnav.export writes the newest
# network.policy -> the layer whose output is the action: clipped (gaussian), scaled
# into the unit disc (gaussian_disc), squashed by tanh (tanh_gaussian,
# deterministic_tanh) or argmax-ed (categorical)
HEADS = {
    "gaussian": "mean",
    "gaussian_disc": "mean",
    "tanh_gaussian": "mean",
    "deterministic_tanh": "mean",
    "categorical": "logits",
}
# network.policy -> how its layer's output becomes the action (policy.json states it)
HEAD_RULES = {
    "categorical": "argmax over the logits layer (PPO logits or DQN Q-values)",
    "gaussian": "the mean layer clipped to [-1, 1] (PPO)",
    "gaussian_disc": "the mean layer divided by max(1, its norm): scaled into the unit disc, "
    "direction kept (PPO, ppo.action_bound=disc)",
    "tanh_gaussian": "tanh of the mean layer (SAC; the log-std layer is unused)",
    "deterministic_tanh": "tanh of the mean layer (TD3, DDPG)",
}
_V1_WEIGHT = re.compile(r"actor/(?:Encoder_0/(Conv|Dense)_(\d+)|(Dense_\d+))/(kernel|bias)")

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


def head_action(kind: str, out: np.ndarray) -> np.ndarray:
    """The action of a head layer's output, by ``network.policy`` (see :data:`HEAD_RULES`)."""
    if kind == "categorical":
        return np.argmax(out, axis=-1)
    if kind in ("tanh_gaussian", "deterministic_tanh"):
        return np.tanh(out)
    if kind == "gaussian":
        return np.clip(out, -1.0, 1.0)
    if kind == "gaussian_disc":
        return out / np.maximum(np.linalg.norm(out, axis=-1, keepdims=True), 1.0)
    raise PolicyFileError(f"network.policy {kind!r} is not a known head (known: {sorted(HEADS)})")


def check_metadata(meta: dict, where: str = "policy.json") -> None:
    """Raise PolicyFileError unless ``meta`` has a supported format_version, a known
    ``network.policy`` head, activation and lidar encoder."""
    version = meta.get("format_version")
    if version not in SUPPORTED_FORMATS:
        raise PolicyFileError(
            f"{where}: format_version {version!r} is not supported (supported: {SUPPORTED_FORMATS})"
        )
    net = meta.get("network", {})
    kind = net.get("policy")
    if kind not in HEADS:
        raise PolicyFileError(
            f"{where}: network.policy {kind!r} is not a known head (known: {sorted(HEADS)})"
        )
    discrete = meta.get("action", {}).get("type") == "discrete"
    if discrete != (kind == "categorical"):
        raise PolicyFileError(
            f"{where}: network.policy {kind!r} does not fit action.type "
            f"{meta.get('action', {}).get('type')!r}"
        )
    if net.get("activation") not in _ACT:
        raise PolicyFileError(
            f"{where}: network.activation {net.get('activation')!r} is not known "
            f"(known: {sorted(_ACT)})"
        )
    if net.get("lidar_encoder") not in ("mlp", "conv"):
        raise PolicyFileError(
            f"{where}: network.lidar_encoder {net.get('lidar_encoder')!r} is not mlp or conv"
        )
    neighbors = net.get("neighbors", "flat")
    if neighbors not in ("flat", *SET_ENCODERS):
        raise PolicyFileError(
            f"{where}: network.neighbors {neighbors!r} is not flat, deepsets or attention"
        )
    if neighbors == "deepsets" and net.get("neighbor_pool") not in POOLS:
        raise PolicyFileError(
            f"{where}: network.neighbor_pool {net.get('neighbor_pool')!r} is not one of {POOLS}"
        )
    # the builder reads observation.*, the evaluation rebuilds the env from env.*: one value
    hide = meta.get("observation", {}).get("hide_beyond_goal", 0.0)
    trained = meta.get("env", {}).get("observation", {}).get("hide_beyond_goal", hide)
    if not isinstance(hide, (int, float)) or not 0 <= hide <= 180 or trained != hide:
        raise PolicyFileError(
            f"{where}: observation.hide_beyond_goal {hide!r} must be degrees in [0, 180], "
            f"equal to env.observation.hide_beyond_goal ({trained!r})"
        )
    velocity_filter(meta, where)
    goal_frame_bearing(meta, where)
    open_space_spec(meta, where)
    route_spec(meta, where)


def goal_frame_bearing(meta: dict, where: str = "policy.json") -> float | None:
    """The bearing (rad) of the ``goal_frame`` section of ``meta`` (None when absent or
    null); PolicyFileError for a bad value or a policy that cannot run in it."""
    data = meta.get("goal_frame")
    if data is None:
        return None
    action, o = meta.get("action", {}), meta.get("observation", {})
    why = goal_frame.unsupported(
        action.get("kinematics"), action.get("type"), float(o.get("lidar_fov", 0.0))
    )
    if why:
        raise PolicyFileError(f"{where}: goal_frame {why}")
    deg = data.get("bearing_deg") if isinstance(data, dict) else None
    if isinstance(deg, bool) or not isinstance(deg, (int, float)) or not math.isfinite(deg):
        raise PolicyFileError(
            f'{where}: goal_frame must be {{"bearing_deg": DEGREES}}, got {data!r}'
        )
    return math.radians(float(deg))


def open_space_spec(meta: dict, where: str = "policy.json") -> OpenSpaceSpec | None:
    """The ``open_space`` section of ``meta`` (None when absent or null); PolicyFileError
    for bad values or a policy without continuous actions (a diff drive's: or with a
    detour)."""
    action = meta.get("action", {})
    if action.get("kinematics") != "diff" or meta.get("open_space") is None:
        return _holonomic_section(meta, "open_space", OpenSpaceSpec.from_dict, where)
    spec = _parse_section(meta, "open_space", OpenSpaceSpec.from_dict, where)
    why = pursuit_unsupported(action.get("type"), spec)
    if why:
        raise PolicyFileError(f"{where}: open_space {why}")
    return spec


def route_spec(meta: dict, where: str = "policy.json") -> RouteSpec | None:
    """The ``route`` section of ``meta``: how the policy follows a global plan when it is
    given one (:mod:`jaxnav.deploy.route`; the setting its evaluation chose), None when
    absent or null; PolicyFileError for bad values or a policy that hides the returns
    beyond its goal (they would hide those beyond the carrot)."""
    data = meta.get("route")
    if data is None:
        return None
    if not isinstance(data, dict):
        raise PolicyFileError(f"{where}: route must be a mapping, got {data!r}")
    if meta.get("observation", {}).get("hide_beyond_goal", 0.0) > 0:
        raise PolicyFileError(
            f"{where}: route cannot go with observation.hide_beyond_goal > 0 (the returns "
            "beyond the carrot would be hidden); remove one"
        )
    try:
        return RouteSpec.from_dict(data)
    except ValueError as e:
        raise PolicyFileError(f"{where}: {e}") from None


def velocity_filter(meta: dict, where: str = "policy.json") -> FilterSpec | None:
    """The ``velocity_filter`` section of ``meta`` (None when absent or null);
    PolicyFileError for bad values or a policy that is not holonomic and continuous."""
    return _holonomic_section(meta, "velocity_filter", FilterSpec.from_dict, where)


def _holonomic_section(meta: dict, key: str, parse, where: str):
    """``parse(meta[key])`` for a deploy-time section that needs a holonomic policy with
    continuous actions (None when absent or null), its errors as PolicyFileError."""
    data = meta.get(key)
    if data is None:
        return None
    action = meta.get("action", {})
    if not supports(action.get("kinematics"), action.get("type")):
        raise PolicyFileError(
            f"{where}: {key} needs a holonomic policy with continuous actions "
            f"(this one: {action.get('kinematics')!r}, {action.get('type')!r})"
        )
    return _parse_section(meta, key, parse, where)


def _parse_section(meta: dict, key: str, parse, where: str):
    """``parse(meta[key])`` for a mapping, its errors as PolicyFileError."""
    data = meta[key]
    if not isinstance(data, dict):
        raise PolicyFileError(f"{where}: {key} must be a mapping, got {data!r}")
    try:
        return parse(data)
    except (TypeError, ValueError) as e:
        raise PolicyFileError(f"{where}: {e}") from None


def upgrade_weights(
    arrays: dict[str, np.ndarray], meta: dict, where: str = "policy.npz"
) -> dict[str, np.ndarray]:
    """The weights under format-2 names (format-1 automatic flax names renamed)."""
    if meta["format_version"] != 1:
        return arrays
    kind = meta["network"]["policy"]
    heads = {"Dense_0": HEADS[kind]}
    if kind == "tanh_gaussian":
        heads["Dense_1"] = "raw_log_std"
    out = {}
    for k, v in arrays.items():
        m = _V1_WEIGHT.fullmatch(k)
        if k in ("obs_mean", "obs_var") or (k == "actor/log_std" and kind == "gaussian"):
            new = k
        elif m and m[1]:
            new = f"actor/encoder/{'conv' if m[1] == 'Conv' else 'hidden'}_{m[2]}/{m[4]}"
        elif m and m[3] in heads:
            new = f"actor/{heads[m[3]]}/{m[4]}"
        else:
            raise PolicyFileError(f"{where}: unexpected weight {k!r} in a format-1 {kind} policy")
        out[new] = v
    return out


class Policy:
    """A deterministic policy: ``act(obs)`` for obs (obs_dim,) or (B, obs_dim).

    ``w`` holds the weights under format-2 names whatever the file's format; ``source``
    names the file in error messages. ``velocity_filter`` is policy.json's safety filter
    (None without one): ``act`` and ``command`` pass the network's action through it,
    ``raw_action`` does not. ``goal_frame`` is policy.json's goal-frame bearing (rad; None
    without one): ``network_action``, ``act`` and ``command`` run the network in that
    frame (:mod:`jaxnav.deploy.goal_frame`), ``raw_action`` in the observation's own.
    ``open_space`` is policy.json's open-space rule (None without one): ``act`` and
    ``command`` send the go-to-goal command where the way is clear
    (:mod:`jaxnav.deploy.open_space`; a diff drive's: the pursuit arc), before the
    velocity filter. ``route`` is
    policy.json's route setting (None without one): the one
    :class:`~jaxnav.deploy.PolicyRunner` follows a plan with unless told another."""

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict, source: str = "policy.npz"):
        check_metadata(meta, str(Path(source).with_suffix(".json")))
        self.w = upgrade_weights(arrays, meta, source)
        self.source = str(source)  # the file it came from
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
        self._head = HEADS[net["policy"]]
        self.velocity_filter = velocity_filter(meta, str(Path(source).with_suffix(".json")))
        self.goal_frame = goal_frame_bearing(meta, str(Path(source).with_suffix(".json")))
        self.open_space = open_space_spec(meta, str(Path(source).with_suffix(".json")))
        self.route = route_spec(meta, str(Path(source).with_suffix(".json")))
        o = meta["observation"]  # the beams' angles (rad), as ObservationBuilder lays them
        self._beam_angles = (
            o["lidar_angle_min"] + o["lidar_angle_increment"] * np.arange(o["num_beams"])
        ).astype(np.float32)
        self._neighbors = net.get("neighbors", "flat")
        self._set = self._neighbors != "flat"
        if self._set:
            self._nstart = int(meta["observation"]["slices"]["neighbors"][0])
            self._nhidden = len(net["neighbor_hidden"])
            self._pool = net.get("neighbor_pool", "mean")
        missing = [k for k in self.weight_names() if k not in self.w]
        if missing:
            raise PolicyFileError(f"{source}: missing weights {missing} (policy.json network)")
        if self._set:  # the set encoder reads its slots un-normalized (any K)
            block = slice(self._nstart, None)
            ident = np.allclose(self.w["obs_mean"][block], 0.0) and np.allclose(
                self.w["obs_var"][block], 1.0, atol=1e-6
            )
            if not ident:
                raise PolicyFileError(
                    f"{source}: a {self._neighbors} policy needs the identity normalizer "
                    "over the neighbour block (re-export it with python -m jaxnav.export)"
                )

    def weight_names(self) -> list[str]:
        """The arrays ``act`` reads (format-2 names)."""
        layers = [f"encoder/conv_{i}" for i in range(self._nconv)]
        if self._set:
            layers += neighbor_layers(self._neighbors, self._nhidden)
        layers += [f"encoder/hidden_{i}" for i in range(self._hidden)] + [self._head]
        names = [f"actor/{layer}/{p}" for layer in layers for p in ("kernel", "bias")]
        return [*names, "obs_mean", "obs_var"]

    def _dense(self, x, name):
        return x @ self.w[f"actor/{name}/kernel"] + self.w[f"actor/{name}/bias"]

    def accepts(self, size: int) -> bool:
        """Whether an observation of ``size`` values fits: exactly ``obs_dim``, or with a
        set encoder of the neighbours, the part before them plus whole slots."""
        if not self._set:
            return size == self.obs_dim
        return size >= self._nstart and (size - self._nstart) % NEIGHBOR_FEATURES == 0

    def _encode(self, x):
        pooled = None
        if self._set:
            slots = x[:, self._nstart :].reshape(x.shape[0], -1, NEIGHBOR_FEATURES)
            pooled = encode_neighbors(
                slots, self.w, self._neighbors, self._nhidden, self._pool, self._act
            )
            x = x[:, : self._nstart]
        if self._conv:
            sl = self.meta["observation"]["slices"]["lidar"]
            frames = int(self.meta["observation"]["frame_stack"])
            beams = int(self.meta["observation"]["num_beams"])
            h = x[:, sl[0] : sl[1]].reshape(-1, frames, beams).transpose(0, 2, 1)
            pad = self._kernel // 2
            for i in range(self._nconv):
                k = self.w[f"actor/encoder/conv_{i}/kernel"]  # (kernel, in, out)
                hp = np.concatenate([h[:, beams - pad :], h, h[:, :pad]], axis=1)
                windows = np.stack([hp[:, j : j + beams] for j in range(self._kernel)], axis=2)
                h = self._act(
                    np.einsum("bwki,kio->bwo", windows, k) + self.w[f"actor/encoder/conv_{i}/bias"]
                )
            x = np.concatenate([h.reshape(h.shape[0], -1), x[:, : sl[0]], x[:, sl[1] :]], axis=1)
        if pooled is not None:
            x = np.concatenate([x, pooled], axis=1)
        for i in range(self._hidden):
            x = self._act(self._dense(x, f"encoder/hidden_{i}"))
        return x

    def raw_action(self, obs: np.ndarray) -> np.ndarray:
        """The network's normalized action: (B, 2) in [-1, 1], or (B,) discrete indices
        (before any velocity filter)."""
        obs = np.asarray(obs, np.float32)
        out = self.head_output(obs[None] if obs.ndim == 1 else obs)
        a = head_action(self.meta["network"]["policy"], out)
        return a[0] if obs.ndim == 1 else a

    def head_output(self, obs: np.ndarray) -> np.ndarray:
        """(B, A) the head layer's output for observations (B, D), before its rule
        (``network.head_rule``): e.g. a Gaussian policy's unclipped mean."""
        x = np.asarray(obs, np.float32)
        if not self.accepts(x.shape[-1]):
            want = f"{self._nstart} + 6 K" if self._set else str(self.obs_dim)
            raise ValueError(
                f"observation has {x.shape[-1]} values, the policy expects "
                f"{want} (see policy.json observation.slices)"
            )
        d = x.shape[-1]
        mean, var = self.w["obs_mean"], self.w["obs_var"]
        if self._set:  # the identity over any number of neighbour slots
            mean = np.concatenate([mean[: self._nstart], np.zeros(d - self._nstart, np.float32)])
            var = np.concatenate([var[: self._nstart], np.ones(d - self._nstart, np.float32)])
        x = np.clip((x - mean) / np.sqrt(var + self._eps), -self._clip, self._clip)
        return self._dense(self._encode(x), self._head)

    def network_action(self, obs: np.ndarray) -> np.ndarray:
        """The network's normalized action in the robot frame: :meth:`raw_action`, run in
        the goal frame when the policy has one (before any velocity filter)."""
        if self.goal_frame is None:
            return self.raw_action(obs)
        x = np.asarray(obs, np.float32)
        o = self.meta["observation"]
        a = goal_frame.in_goal_frame(
            self.raw_action, np.atleast_2d(x), o["slices"], int(o["num_beams"]), self.goal_frame
        )
        return a[0] if x.ndim == 1 else a

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The normalized action to send (what :meth:`ObservationBuilder.record_action`
        takes): :meth:`network_action`, replaced by the go-to-goal command where the way
        is clear when the policy has an open-space rule, through the velocity filter
        when it has one."""
        a = self.network_action(obs)
        if self.velocity_filter is None and self.open_space is None:
            return a
        o = self.meta["observation"]
        x = np.asarray(obs, np.float32)
        x2, a = np.atleast_2d(x), np.atleast_2d(a)
        slices, max_range = o["slices"], float(o["lidar_max_range"])
        if self.open_space is not None and self.meta["action"]["kinematics"] == "diff":
            a = self.pursued(x2, a, self.open_space)
        elif self.open_space is not None:
            a, _ = open_space(x2, a, slices, self._beam_angles, max_range, self.open_space)
        if self.velocity_filter is not None:
            a, _ = filter_velocity(
                x2, a, slices, self._beam_angles, max_range, self.velocity_filter
            )
        return a[0] if x.ndim == 1 else a

    def pursued(self, obs: np.ndarray, action: np.ndarray, spec: OpenSpaceSpec) -> np.ndarray:
        """Continuous diff-drive actions (B, 2) for observations (B, D), replaced by the
        pursuit arc's command where the way is clear
        (:func:`jaxnav.deploy.open_space.pursue` with this robot's limits)."""
        o, r = self.meta["observation"], self.meta["robot"]
        # no limit recorded: none (a finite stand-in keeps inf * 0 out of the arithmetic)
        acc = float(r.get("max_acc_w") or 1e9)
        limits = (float(r["min_v"]), float(r["max_w"]), acc)
        x = np.asarray(obs, np.float32)
        max_range = float(o["lidar_max_range"])
        return pursue(x, action, o["slices"], self._beam_angles, max_range, spec, *limits)[0]

    def command(self, obs: np.ndarray) -> np.ndarray:
        """Physical command(s) for observation(s): (v m/s, omega rad/s) for differential
        drive or body (vx, vy) m/s for holonomic robots; (2,) or (B, 2). A holonomic
        robot's speed scale is the top speed its observation states (the ``self``
        slot), as in the simulator, where each robot scales by its own."""
        x = np.asarray(obs, np.float32)
        own = None
        if self.meta["action"]["kinematics"] == "holonomic":
            own = x[..., self.meta["observation"]["slices"]["self"][0] + 1]
        return self.command_of(self.act(x), own)

    def command_of(self, action: np.ndarray, max_v=None) -> np.ndarray:
        """The physical command(s) of normalized action(s) from :meth:`act` (see
        :meth:`command`); ``max_v`` (m/s, scalar or (B,)) the robot's top speed, by
        default the top of policy.json's ``robot.max_v`` range."""
        a = action
        if self.discrete:
            table = np.asarray(self.meta["action"]["table"], np.float32)
            a = table[a]
        robot = self.meta["robot"]
        min_v, max_w = robot["min_v"], robot["max_w"]
        max_v = np.asarray(robot["max_v"][1] if max_v is None else max_v, np.float32)
        a = np.asarray(a, np.float32)
        if self.meta["action"]["kinematics"] == "diff":
            if self.discrete:
                v = np.clip(a[..., 0] * max_v, min_v, max_v)
            else:
                v = min_v + 0.5 * (a[..., 0] + 1.0) * (max_v - min_v)
            return np.stack([v, a[..., 1] * max_w], axis=-1)
        top = max_v[..., None]  # per row
        vel = a * top
        n = np.linalg.norm(vel, axis=-1, keepdims=True)
        return vel * np.minimum(1.0, top / np.maximum(n, 1e-12))


def load_policy(path: str | Path) -> Policy:
    """Load ``policy.npz`` (and the ``policy.json`` beside it), verifying the sha256.

    ``path`` may also be an export folder or a shipped policy's name
    (``load_policy("turtlebot3-generalist")``): see :func:`jaxnav.deploy.resolve_policy`.
    """
    from jaxnav.deploy.resolve import resolve_policy  # it imports this module

    path = resolve_policy(str(path))
    meta_path = path.with_suffix(".json")
    try:
        meta = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise PolicyFileError(
            f"{meta_path}: missing (exported policies are an .npz and a .json side by side)"
        ) from None
    check_metadata(meta, str(meta_path))
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    if weights_sha256(arrays) != meta.get("sha256"):
        raise PolicyFileError(
            f"{path}: weights do not match the sha256 in {meta_path.name} "
            "(file modified or mismatched pair)"
        )
    return Policy(arrays, meta, str(path))
