"""Failed cases: written by evaluation, replayed bit for bit, probed, trained on.

``failures.npz`` (NumPy, ``allow_pickle=False``) holds one group per suite, keyed
``g{i}/...``: the suite name and version, the env config it ran (JSON), and per failed
case the controller, the episode index, the episode key (``jax.random`` key data) and
the full initial world, agents and pedestrians as the simulator reset them. Replaying a
case runs the same env config from the same key (the world of a key does not depend on
the wrapper stack, see :func:`jaxnav.wrappers.base.own_key`), so it is the same episode
bit for bit for the same controller. Training reads the worlds and agents back as a
failure bank (``env.scenario.failure_bank``).
"""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.config import ConfigError, EnvConfig, from_dict, to_dict
from jaxnav.sim.types import Agents, Pedestrians, World

FORMAT = 1
_PARTS = (("world", World), ("agents", Agents), ("peds", Pedestrians))


@dataclasses.dataclass
class FailureGroup:
    """The failed cases of one suite.

    Attributes:
        suite, version: the suite. env: the env config the cases ran in.
        controller: (F,) names. episode: (F,) indices in the suite. keys: (F, 2) uint32.
        initial: (World, Agents, Pedestrians) with a leading case axis F.
        batch: the number of worlds of the rollout that found them (replays run at
            this batch size: see :func:`jaxnav.eval.evaluate.rollout_suite`).
    """

    suite: str
    version: int
    env: EnvConfig
    controller: np.ndarray
    episode: np.ndarray
    keys: np.ndarray
    initial: tuple
    batch: int = 0

    @property
    def size(self) -> int:
        return int(self.episode.shape[0])


def failed_mask(success: np.ndarray) -> np.ndarray:
    """(E,) episodes in which some agent did not reach its goal."""
    return ~np.all(np.asarray(success), axis=1)


def select(initial: tuple, index: np.ndarray) -> tuple:
    """The cases ``index`` of stacked (World, Agents, Pedestrians) (host arrays)."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[index], initial)


def save_failures(path: str | Path, groups: list[FailureGroup]) -> Path:
    """Write ``groups`` to ``path`` (``.npz``)."""
    arrays: dict[str, np.ndarray] = {"format": np.asarray(FORMAT)}
    for i, g in enumerate(groups):
        p = f"g{i}/"
        arrays[p + "suite"] = np.asarray(g.suite)
        arrays[p + "version"] = np.asarray(g.version)
        arrays[p + "env"] = np.asarray(json.dumps(to_dict(g.env)))
        arrays[p + "controller"] = np.asarray(g.controller, dtype=str)
        arrays[p + "episode"] = np.asarray(g.episode, np.int64)
        arrays[p + "keys"] = np.asarray(g.keys, np.uint32)
        arrays[p + "batch"] = np.asarray(g.batch or g.size)
        for (part, cls), value in zip(_PARTS, g.initial):
            for f in dataclasses.fields(cls):
                arrays[f"{p}{part}/{f.name}"] = np.asarray(getattr(value, f.name))
    path = Path(path)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    path.write_bytes(buf.getvalue())
    return path


def load_failures(path: str | Path, key: str = "replay") -> list[FailureGroup]:
    """Read a ``failures.npz``. Errors name ``key`` (the option that gave the path)."""
    path = Path(path).expanduser()
    if not path.exists():
        raise ConfigError(key, f"no such file {path}")
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except (OSError, ValueError) as e:
        raise ConfigError(key, f"{path}: not a failures file ({e})".splitlines()[0]) from None
    if int(data.get("format", -1)) != FORMAT:
        raise ConfigError(key, f"{path}: not a jaxnav failures file (format {FORMAT})")
    groups = []
    i = 0
    while f"g{i}/suite" in data:
        p = f"g{i}/"
        size = int(data[p + "episode"].shape[0])
        parts = []
        for part, cls in _PARTS:
            fill = {}
            if part == "agents" and f"{p}agents/present" not in data:  # before agents_range
                fill["present"] = np.ones_like(data[f"{p}agents/done"], bool)
            parts.append(_load_part(cls, data, f"{p}{part}/", size, fill))
        env = from_dict(EnvConfig, json.loads(str(data[p + "env"])), "env")
        groups.append(
            FailureGroup(
                str(data[p + "suite"]),
                int(data[p + "version"]),
                env,
                data[p + "controller"],
                data[p + "episode"],
                data[p + "keys"],
                tuple(parts),
                int(data.get(p + "batch", 0)),
            )
        )
        i += 1
    return groups


def _load_part(cls: type, data: dict, prefix: str, size: int, fill: dict | None = None):
    """``cls`` (World, Agents or Pedestrians) of ``size`` stacked cases from ``data``; a
    field newer than the file takes ``fill[name]`` or else its default for every case
    (e.g. ``World.entry``)."""
    values = {}
    for f in dataclasses.fields(cls):
        if prefix + f.name in data:
            values[f.name] = data[prefix + f.name]
        elif fill and f.name in fill:
            values[f.name] = fill[f.name]
        elif f.default_factory is not dataclasses.MISSING:
            d = np.asarray(f.default_factory())
            values[f.name] = np.broadcast_to(d, (size, *d.shape)).copy()
        else:
            raise KeyError(prefix + f.name)
    return cls(**values)


def failure_bank(path: str, spec, num_agents: int) -> tuple:
    """The failure bank for training: every case of ``path`` whose shapes fit the
    training env (same agent count and padded sizes), stacked (World, Agents,
    Pedestrians) as jax arrays.

    Raises:
        ConfigError: naming ``env.scenario.failure_bank`` when the file is unreadable or
            no case fits.
    """
    key = "env.scenario.failure_bank"
    fits, seen = [], []
    for g in load_failures(path, key):
        world, agents, peds = g.initial
        shape = (
            agents.pos.shape[1],
            world.segments.shape[1],
            world.circles.shape[1],
            world.boxes.shape[1],
            peds.pos.shape[1],
        )
        seen.append(f"{g.suite}: {shape}")
        want = (num_agents, spec.max_segments, spec.max_circles, spec.max_boxes)
        if shape[:4] == want and shape[4] == spec.max_pedestrians:
            fits.append(g.initial)
    if not fits:
        raise ConfigError(
            key,
            f"{path} has no case with (agents, max_segments, max_circles, max_boxes, "
            f"max_pedestrians) = ({num_agents}, {spec.max_segments}, {spec.max_circles}, "
            f"{spec.max_boxes}, {spec.max_pedestrians}); it holds {'; '.join(seen)}",
        )
    stacked = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *fits)
    return jax.tree_util.tree_map(jnp.asarray, stacked)


def vulnerability(
    env,
    params,
    controller,
    states: Any,
    obs: jax.Array,
    key: jax.Array,
    samples: int = 32,
    noise: float = 0.02,
) -> jax.Array:
    """The fraction of perturbed observations after which the policy's action still
    collides within one step, for each given pre-impact state.

    Args:
        env: the bare env (a one-step check without wrappers: the state is exact).
        params: its params.
        controller: ``act(key, obs, state, params) -> action`` (see
            :mod:`jaxnav.eval.controller`); only its observation is perturbed.
        states: bare EnvStates with a leading axis P (states of the last second before
            an impact).
        obs: (P, N, D) the observations the policy saw in those states.
        key: noise key.
        samples: perturbations per state.
        noise: std of the Gaussian added to every lidar range (m).

    Returns:
        (P, N) fraction of the ``samples`` perturbed observations for which the agent
        collides on the next step (NaN for agents already done).
    """
    lo, hi = env.layout.slices["lidar"]
    scale = params.lidar.max_range  # lidar values are ranges / max_range

    def one(state, o, k):
        def trial(kk):
            eps = noise / scale * jax.random.normal(kk, (o.shape[0], hi - lo))
            pert = o.at[:, lo:hi].add(eps)
            _, _, _, _, _, info = env.step(kk, state, controller(kk, pert, state, params), params)
            return info["collision"]

        hits = jax.vmap(trial)(jax.random.split(k, samples))  # (samples, N)
        frac = jnp.mean(hits.astype(jnp.float32), axis=0)
        return jnp.where(state.agents.done, jnp.nan, frac)

    p = obs.shape[0]
    return jax.vmap(one)(states, obs, jax.random.split(key, p))
