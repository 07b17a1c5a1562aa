"""Evaluate one controller on one suite: rollout, shortest paths, metrics, failures.

:func:`evaluate_suite` is what ``python -m jaxnav.eval`` runs per (controller, suite);
:func:`robustness` repeats it under each sensor perturbation of :data:`PERTURBATIONS`.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.config import EnvConfig, SensorConfig, from_dict, to_dict
from jaxnav.eval.controller import Loaded
from jaxnav.eval.rollout import check_observation, eval_env, make_rollout, to_trajectories
from jaxnav.eval.suites import Suite, suite_env
from jaxnav.eval.trajectory import Trajectories

# robustness=true: each perturbation alone (env.sensors values), then all combined (but
# dropout-inf, which is dropout as a raw driver reports it)
PERTURBATIONS: dict[str, dict[str, Any]] = {
    "noise": {"range_noise": [0.01, 0.02]},  # std 0.01 m + 2% of the range
    "drift": {"range_scale": [0.97, 0.97]},  # ranges read 3% short
    "offset": {"angle_offset": [0.05, 0.05]},  # lidar mounted 0.05 rad off
    "latency": {"act_latency": [0.08, 0.08]},  # 80 ms actuation delay (rounded up to steps)
    # 5% of beams without return, read as max range: what jaxnav.deploy makes of a
    # driver's inf or a reading above range_max (REP 117: no return)
    "dropout": {"dropout": 0.05, "dropout_value": "max"},
    "odometry": {"odom_noise": 0.02},  # noise on own velocity and goal (m, rad)
    # the same beams reported as inf, by a pipeline that forwards the driver's value
    "dropout-inf": {"dropout": 0.05, "dropout_value": "inf"},
}
COMBINED = tuple(k for k in PERTURBATIONS if k != "dropout-inf")
# and, for a policy that observes neighbours, its neighbour tracks missing (not combined:
# a tracking fault, not the sensor realism the columns above model)
TRACK_PERTURBATIONS: dict[str, dict[str, Any]] = {
    "track-dropout": {"track_dropout": 0.2},  # each track missing on 20% of the steps
    "no-tracks": {"tracks_lost": 1.0},  # no tracks at all: the others on the lidar only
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
    initial: tuple = ()


def _rollout(loaded: Loaded, cfg: EnvConfig, keys: jax.Array, label: str = "", **kw):
    """``loaded`` in the evaluation env of ``cfg`` (ORCA pedestrians for
    ``pedestrian_motion=policy``, make_env's default), the observation size checked.
    Returns ``(env, params, run, args)``: ``jax.jit(run)(*args)`` plays the episodes of
    ``keys`` (``kw`` to :func:`make_rollout`). A controller that follows a route gets
    each episode's plan (:func:`jaxnav.eval.plans.plan_routes`) in ``args``."""
    env, params = eval_env(cfg)
    what = f"{loaded.name} on {label or cfg.scenario.name}"
    check_observation(env, loaded.expected_size(env), what)
    bare = env.unwrapped
    if loaded.route is None:
        run = make_rollout(env, params, loaded.controller(bare), cfg.max_steps, **kw)
        return env, params, run, (keys,)
    from jaxnav.eval.plans import plan_routes

    plan = tuple(jnp.asarray(x) for x in plan_routes(env, params, keys, loaded.route))
    make = lambda p: loaded.controller(bare, p)
    run = make_rollout(env, params, make, cfg.max_steps, plans=True, **kw)
    return env, params, run, (keys, plan)


def reference_paths(
    traj: Trajectories, cfg: EnvConfig, keep_paths: int = 0
) -> tuple[np.ndarray | None, dict]:
    """(E, N) shortest static-map path lengths to the goal's tolerance disc (None without
    scikit-image) and up to ``keep_paths`` episodes' paths for the pictures."""
    from jaxnav.eval.shortest_path import shortest_paths

    try:
        lengths, paths = shortest_paths(traj, return_paths=keep_paths)
    except ImportError:  # the [eval] extra is missing
        return None, {}
    # an episode ends on the goal's tolerance disc: so does the reference (the last leg
    # of an any-angle shortest path is straight)
    return np.maximum(lengths - cfg.goal_tolerance, 0.0), paths


def rollout_suite(
    loaded: Loaded,
    cfg: EnvConfig,
    keys: jax.Array,
    obs_every: int = 0,
    label: str = "",
    batch: int | None = None,
) -> tuple[Trajectories, tuple, float, float]:
    """Run ``loaded`` in env ``cfg`` for one episode per key. Returns the trajectories,
    the initial (World, Agents, Pedestrians) of each episode (host arrays), the wall time
    (s, compile included) and the compile time (s).

    ``batch``: run that many worlds (the keys repeated) and keep the first ones. XLA may
    round a batched matmul differently for another batch size, and over hundreds of
    steps that can flip an outcome; replaying failed cases at the batch size of the
    evaluation that found them reproduces them bit for bit.
    """
    n = int(np.shape(keys)[0])
    if batch is not None and batch > n:
        keys = jnp.asarray(np.resize(np.asarray(keys), (batch, *np.shape(keys)[1:])))
    env, params, run, args = _rollout(loaded, cfg, keys, label, obs_every=obs_every)
    t0 = time.perf_counter()
    compiled = jax.jit(run).lower(*args).compile()
    t1 = time.perf_counter()
    record = jax.block_until_ready(compiled(*args))
    t2 = time.perf_counter()
    record = jax.tree_util.tree_map(lambda x: x[:n], record)
    initial = jax.device_get(record["initial"])
    traj = to_trajectories(record, cfg.dt, cfg.goal_tolerance, params.grids)
    return traj, initial, t2 - t0, t1 - t0


def probe(
    loaded: Loaded, cfg: EnvConfig, traj: Trajectories, keys: np.ndarray, max_cases: int = 32
) -> dict | None:
    """The vulnerability probe (:func:`jaxnav.eval.failures.vulnerability`) on the
    collisions of ``traj`` (at most ``max_cases`` episodes), replayed to recover the
    states of the last second before each impact. None without collisions, and for a
    controller that follows a route (the probe replays single states, without their
    episode's plan)."""
    from jaxnav.eval.failures import vulnerability

    hit = np.argwhere(traj.collision_kind > 0)  # (P, 2) episode, agent
    if hit.shape[0] == 0 or loaded.route is not None:
        return None
    episodes = np.unique(hit[:, 0])[:max_cases]
    env, params, run, args = _rollout(loaded, cfg, jnp.asarray(keys[episodes]), states=True)
    rec = jax.device_get(jax.jit(run)(*args))
    # impact times from this rerun itself: a smaller batch may round differently (see
    # rollout_suite), so the rerun's collisions are the ones whose states it holds
    kinds, steps = np.asarray(rec["collision_kind"]), np.asarray(rec["steps"])
    last = max(1, round(1.0 / cfg.dt))  # steps in the last second before impact
    pick_e, pick_t, agent, before = [], [], [], []
    for i in range(len(episodes)):
        for n in np.flatnonzero(kinds[i] > 0):
            t_hit = int(steps[i, n]) - 1  # the step during which it collided
            for t in range(max(0, t_hit - last + 1), t_hit + 1):
                pick_e.append(i), pick_t.append(t), agent.append(n), before.append(t_hit - t)
    take = lambda x: np.asarray(x)[np.asarray(pick_e), np.asarray(pick_t)]
    states = jax.tree_util.tree_map(take, rec["state_before"])
    obs = take(rec["obs_before"])
    controller = loaded.controller(env.unwrapped)
    frac = jax.jit(lambda s, o, k: vulnerability(env.unwrapped, params, controller, s, o, k))(
        states, jnp.asarray(obs), jax.random.PRNGKey(0)
    )
    frac = np.asarray(frac)[np.arange(len(agent)), np.asarray(agent)]
    return {
        "collisions": int((kinds > 0).sum()),
        "states": len(agent),
        "fragile_fraction": float(np.nanmean(frac)),
        # the step of impact itself is fragile by construction; earlier ones tell how
        # soon the policy's choice became irreversible
        "by_steps_before_impact": {
            int(b): float(np.nanmean(frac[np.asarray(before) == b])) for b in sorted(set(before))
        },
        "per_state": np.round(frac, 4).tolist(),
    }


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
    cfg = suite_env(suite, loaded.env, overrides)
    if sensors is not None:
        cfg = dataclasses.replace(cfg, sensors=sensors)
    keys = suite.keys(episodes or suite.episodes, seed)
    return evaluate_config(
        loaded, cfg, keys, suite.name, suite.version, astar, keep_paths, obs_every
    )


def evaluate_config(
    loaded: Loaded,
    cfg: EnvConfig,
    keys: jax.Array,
    name: str,
    version: int = 0,
    astar: bool = True,
    keep_paths: int = 12,
    obs_every: int = 0,
    batch: int | None = None,
) -> SuiteResult:
    """Evaluate ``loaded`` in env ``cfg``, one episode per key (a suite, or the failed
    cases of a failures file at their original ``batch`` size); see
    :func:`evaluate_suite` and :func:`rollout_suite`."""
    from jaxnav.eval.metrics import aggregate, episode_metrics

    traj, initial, wall, comp = rollout_suite(loaded, cfg, keys, obs_every, name, batch)
    paths: dict = {}
    astar_s = 0.0
    if astar and cfg.scenario.max_pedestrians == 0:  # moving obstacles: no static map
        t = time.perf_counter()
        traj.shortest, paths = reference_paths(traj, cfg, keep_paths)
        astar_s = time.perf_counter() - t
    if traj.shortest is None:
        traj.shortest = np.full(traj.radius.shape, np.nan, np.float32)
    per = episode_metrics(traj)
    return SuiteResult(
        loaded.name,
        name,
        version,
        cfg,
        traj,
        np.asarray(jax.device_get(keys)),
        per,
        aggregate(per, traj),
        paths,
        wall,
        comp,
        astar_s,
        initial,
    )


def perturbed_sensors(names: list[str]) -> SensorConfig:
    """Perfect sensors with the perturbations ``names`` of :data:`PERTURBATIONS`."""
    data = to_dict(SensorConfig())
    for name in names:
        data.update({**PERTURBATIONS, **TRACK_PERTURBATIONS}[name])
    return from_dict(SensorConfig, data, "env.sensors")


def robustness_runs(cfg: EnvConfig) -> dict[str, list[str]]:
    """The robustness sweep's runs in env ``cfg``: {column: perturbation names}, clean
    first; the track columns only where the observation has neighbour slots."""
    runs = {"clean": [], **{k: [k] for k in PERTURBATIONS}, "combined": list(COMBINED)}
    if cfg.observation.num_neighbors > 0:
        runs.update({k: [k] for k in TRACK_PERTURBATIONS})
    return runs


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
    """Success under perfect sensors and under each perturbation alone and all combined
    (:data:`COMBINED`), on the same worlds, and with missing neighbour tracks
    (:data:`TRACK_PERTURBATIONS`) for a policy with neighbour slots. Returns {name:
    {"success": rate, "delta": paired Δ points}}."""
    runs = robustness_runs(suite_env(suite, loaded.env, overrides))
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
