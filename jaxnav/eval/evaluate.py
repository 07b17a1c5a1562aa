"""Evaluate one controller on one suite: rollout, shortest paths, metrics, failures.

:func:`evaluate_suite` is what ``python -m jaxnav.eval`` runs per (controller, suite);
:func:`robustness` repeats it under each sensor perturbation of :data:`PERTURBATIONS`.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import jax
import numpy as np

from jaxnav.config import EnvConfig, SensorConfig, to_dict
from jaxnav.eval.controller import Loaded
from jaxnav.eval.rollout import check_observation, eval_env, make_rollout, to_trajectories
from jaxnav.eval.suites import Suite, suite_env
from jaxnav.eval.trajectory import Trajectories

# robustness=true: each perturbation alone (env.sensors values), then all combined
PERTURBATIONS: dict[str, dict[str, Any]] = {
    "noise": {"range_noise": [0.01, 0.02]},  # std 0.01 m + 2% of the range
    "drift": {"range_scale": [0.97, 0.97]},  # ranges read 3% short
    "offset": {"angle_offset": [0.05, 0.05]},  # lidar mounted 0.05 rad off
    "latency": {"act_latency": [0.08, 0.08]},  # 80 ms actuation delay (rounded up to steps)
    "dropout": {"dropout": 0.05, "dropout_value": "inf"},  # 5% of beams without return
    "odometry": {"odom_noise": 0.02},  # noise on own velocity and goal (m, rad)
}


@dataclasses.dataclass
class SuiteResult:
    """What one controller did on one suite.

    Attributes:
        controller, suite: names. version: the suite's version. env: the env config run.
        traj: the recorded episodes. keys: (E, 2) their keys.
        metrics: {name: (E, N)} per agent-episode values. aggregate: {name: stats}.
        astar_paths: a few shortest paths {(e, n): (P, 2)} for the pictures.
        wall_s: rollout seconds (compile included); compile_s: of which compiling.
    """

    controller: str
    suite: str
    version: int
    env: EnvConfig
    traj: Trajectories
    keys: np.ndarray
    metrics: dict[str, np.ndarray]
    aggregate: dict[str, dict]
    astar_paths: dict
    wall_s: float
    compile_s: float
    astar_s: float = 0.0


def _pedestrian_policy(cfg: EnvConfig):
    if cfg.scenario.pedestrian_motion != "policy":
        return None
    from jaxnav.baselines.orca import orca_pedestrian_policy

    return orca_pedestrian_policy


def rollout_suite(
    loaded: Loaded, cfg: EnvConfig, keys: jax.Array, obs_every: int = 0, label: str = ""
) -> tuple[Trajectories, float, float]:
    """Run ``loaded`` in env ``cfg`` for one episode per key. Returns the trajectories,
    the wall time (s, compile included) and the compile time (s)."""
    env, params = eval_env(cfg, _pedestrian_policy(cfg))
    check_observation(env, loaded.obs_size, f"{loaded.name} on {label or cfg.scenario.name}")
    controller = loaded.make(env.unwrapped)
    run = jax.jit(make_rollout(env, params, controller, cfg.max_steps, obs_every))
    t0 = time.perf_counter()
    compiled = run.lower(keys).compile()
    t1 = time.perf_counter()
    record = jax.block_until_ready(compiled(keys))
    t2 = time.perf_counter()
    return to_trajectories(record, cfg.dt), t2 - t0, t1 - t0


def evaluate_suite(
    loaded: Loaded,
    suite: Suite,
    episodes: int | None = None,
    seed: int = 0,
    overrides: dict | None = None,
    astar: bool = True,
    keep_paths: int = 12,
    obs_every: int = 0,
    sensors: dict | None = None,
) -> SuiteResult:
    """Evaluate ``loaded`` on ``suite`` (``episodes`` worlds, default the suite's).

    ``overrides``: a nested env mapping applied over the suite (the CLI's ``env.*``).
    ``sensors``: replace the policy's ``env.sensors`` (the robustness sweep).
    ``astar``: compute shortest paths on the static map (needs scikit-image; skipped
    for worlds with pedestrians, whose free space moves).
    """
    from jaxnav.eval.metrics import aggregate, episode_metrics

    cfg = suite_env(suite, loaded.env, overrides)
    if sensors is not None:
        cfg = dataclasses.replace(cfg, sensors=sensors)
    n = episodes or suite.episodes
    keys = suite.keys(n, seed)
    traj, wall, comp = rollout_suite(loaded, cfg, keys, obs_every, suite.name)
    paths: dict = {}
    astar_s = 0.0
    if astar and cfg.scenario.max_pedestrians == 0:
        try:
            from jaxnav.eval.shortest_path import shortest_paths
        except ImportError:  # pragma: no cover - the [eval] extra is missing
            shortest_paths = None
        if shortest_paths is not None:
            t = time.perf_counter()
            try:
                traj.shortest, paths = shortest_paths(traj, return_paths=keep_paths)
            except ImportError:
                traj.shortest = None
            astar_s = time.perf_counter() - t
    if traj.shortest is None:
        traj.shortest = np.full(traj.radius.shape, np.nan, np.float32)
    per = episode_metrics(traj)
    return SuiteResult(
        loaded.name,
        suite.name,
        suite.version,
        cfg,
        traj,
        np.asarray(jax.device_get(keys)),
        per,
        aggregate(per, traj),
        paths,
        wall,
        comp,
        astar_s,
    )


def clean_sensors() -> SensorConfig:
    """Perfect sensors and actuators (the robustness sweep's reference)."""
    return SensorConfig()


def perturbed_sensors(names: list[str]) -> SensorConfig:
    """Perfect sensors with the perturbations ``names`` of :data:`PERTURBATIONS`."""
    data = to_dict(SensorConfig())
    for name in names:
        data.update(PERTURBATIONS[name])
    from jaxnav.config import from_dict

    return from_dict(SensorConfig, data, "env.sensors")


def paired_delta(clean: np.ndarray, other: np.ndarray) -> dict:
    """Δ of a per-agent-episode rate (points), paired over the same worlds: mean and a
    95% interval from the episode-clustered standard error of the differences."""
    d = (other.astype(np.float64) - clean.astype(np.float64)).reshape(clean.shape[0], -1)
    per_episode = d.mean(axis=1)
    m = float(per_episode.mean())
    se = float(per_episode.std(ddof=1) / np.sqrt(len(per_episode))) if len(per_episode) > 1 else 0.0
    return {"mean": 100 * m, "ci_low": 100 * (m - 1.96 * se), "ci_high": 100 * (m + 1.96 * se)}


def robustness(
    loaded: Loaded,
    suite: Suite,
    episodes: int | None = None,
    seed: int = 0,
    overrides: dict | None = None,
) -> dict[str, dict]:
    """Success under perfect sensors and under each perturbation alone and all combined,
    on the same worlds. Returns {name: {"success": rate, "delta": paired Δ points}}."""
    runs = {"clean": [], **{k: [k] for k in PERTURBATIONS}, "combined": list(PERTURBATIONS)}
    out, base = {}, None
    for name, pert in runs.items():
        res = evaluate_suite(
            loaded, suite, episodes, seed, overrides, astar=False, sensors=perturbed_sensors(pert)
        )
        s = res.traj.success
        if base is None:
            base = s
        out[name] = {
            "success": float(s.mean()),
            "collision": float((res.traj.collision_kind > 0).mean()),
            "delta": paired_delta(base, s),
            "wall_s": res.wall_s,
        }
    return out
