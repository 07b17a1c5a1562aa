"""Trajectory metrics: a registry of per-agent-episode metrics, their aggregation with
95 % confidence intervals, the GA3C-CADRL failure line and the field acceptance checks.

Every metric is a pure function of a :class:`~jaxnav.eval.trajectory.Trajectories`
returning one value per agent-episode, (E, N) float, NaN where undefined. Register one
with :func:`register_metric` and :func:`episode_metrics`, :func:`aggregate` (and so
eval.json and the report) pick it up::

    register_metric("mean_speed", lambda t: ..., unit="m/s", higher_is_better=True)

``over="success"`` metrics (times, path lengths and ratios) are only defined for agents
that reached their goal: :meth:`Metric.compute` sets the others to NaN. Outcomes, SPL,
smoothness and safety are over all agents (a stuck robot's dithering and a colliding
robot's approach count).

Choices where the issue left room (each also in its metric's docstring):

* Straight-line and shortest-path references end where an episode ends: at the goal's
  tolerance disc (``traj.goal_tolerance``), so ``extra_time``, ``extra_distance`` and the
  A* ratio of a perfect run are 0, 0 and 1.
* ``spl`` uses ``traj.shortest`` where finite, else the straight line (a lower bound of
  the shortest path, so it errs towards higher SPL on cluttered maps).
* ``sharp_turns_per_10m``: the path is resampled every 0.1 m of arc length; a turn is a
  maximal run of resampled points with |curvature| > 0.5 rad/m and one curvature sign
  (gaps up to 0.3 m allowed, so a turn drawn with long chords is one turn), counted if
  it turns by at least 0.2 rad (wobbles of a few degrees are not turns). Per 10 m of path;
  NaN on paths shorter than 1 m.
* ``mean_abs_jerk``: the magnitude of the third difference of positions over dt^3
  (vector jerk: turning at constant speed has jerk v * omega^2), averaged over the
  windows of 3 consecutive active steps.
* ``near_miss_*`` read the lidar, which measures from the robot centre: the 0.15 m
  threshold is a gap of 0.15 m - radius to the obstacle's surface.

Confidence intervals: the agents of one episode share a world and interact, so their
outcomes are correlated. Intervals are episode-clustered: continuous metrics use the
cluster-robust standard error of the mean (sums of residuals per episode); rates use
the Wilson score interval at the effective sample size ``n / deff``, with the design
effect ``deff`` the ratio of the clustered to the independent variance (at least 1).
With one agent per episode both reduce to the usual independent intervals; with a
single episode they fall back to treating its agents as independent.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, Literal

import numpy as np

from jaxnav.deploy.progress import ProgressChecker
from jaxnav.eval.trajectory import Trajectories
from jaxnav.sim.collision import KIND_NAMES

Z95 = 1.959963984540054  # two-sided 95 % normal quantile

# Thresholds of the safety and smoothness metrics.
NEAR_MISS_RANGE = 0.15  # m, lidar reading (from the robot centre)
DISCOMFORT_GAP = 0.2  # m, disc edge to the nearest robot or pedestrian disc edge
SHARP_TURN_DS = 0.1  # m, arc-length resampling step
SHARP_TURN_CURVATURE = 0.5  # rad/m
SHARP_TURN_GAP = 0.3  # m of straighter path a turn may contain
SHARP_TURN_MIN_ANGLE = 0.2  # rad, the least heading change counted as a turn
MIN_RATE_PATH = 1.0  # m, the shortest path whose turns per 10 m are reported

# Field acceptance thresholds.
MAX_PATH_RATIO = 1.15
MAX_SHARP_TURNS_PER_10M = 8.0
MAX_VELOCITY_FLUCTUATION = 0.25
MAX_ROBUST_SUCCESS_DROP = 0.05  # 5 percentage points

MetricFn = Callable[[Trajectories], np.ndarray]
Over = Literal["all", "success"]
Kind = Literal["rate", "continuous", "time"]


@dataclasses.dataclass(frozen=True)
class Metric:
    """A registered metric.

    Attributes:
        name: key in eval.json (``/`` groups, as in ``collision/wall``).
        fn: ``fn(traj) -> (E, N)`` float, NaN where undefined.
        unit: e.g. ``"m"``, ``"s"``, ``"fraction"``.
        over: ``"all"`` agents, or ``"success"``: only agents that reached the goal.
        higher_is_better: the direction a report should colour.
        kind: ``"rate"`` (0/1 per agent-episode: Wilson interval), ``"continuous"``
            (normal interval) or ``"time"`` (continuous, with percentiles).
        description: one line for the report.
        percentiles: also report the 50/75/90th percentiles (a continuous metric whose
            tail matters, e.g. a distance; ``"time"`` metrics get them regardless).
    """

    name: str
    fn: MetricFn
    unit: str
    over: Over = "all"
    higher_is_better: bool = False
    kind: Kind = "continuous"
    description: str = ""
    percentiles: bool = False

    def compute(self, traj: Trajectories) -> np.ndarray:
        """(E, N) float values, NaN outside ``over``."""
        values = np.asarray(self.fn(traj), dtype=np.float64)
        expected = (traj.num_episodes, traj.num_agents)
        if values.shape != expected:
            raise ValueError(f"metric {self.name!r} returned {values.shape}, not {expected}")
        if self.over == "success":
            values = np.where(np.asarray(traj.success, bool), values, np.nan)
        return values


METRICS: dict[str, Metric] = {}


def register_metric(
    name: str,
    fn: MetricFn,
    unit: str,
    over: Over = "all",
    higher_is_better: bool = False,
    kind: Kind = "continuous",
    description: str = "",
    replace: bool = False,
    percentiles: bool = False,
) -> Metric:
    """Add a metric to :data:`METRICS` (see :class:`Metric` for the arguments).

    Raises:
        ValueError: ``name`` is taken (unless ``replace``), or ``over``/``kind`` unknown.
    """
    if over not in ("all", "success"):
        raise ValueError(f"over must be 'all' or 'success', not {over!r}")
    if kind not in ("rate", "continuous", "time"):
        raise ValueError(f"kind must be 'rate', 'continuous' or 'time', not {kind!r}")
    if name in METRICS and not replace:
        raise ValueError(f"metric {name!r} is already registered (pass replace=True)")
    description = description or " ".join((fn.__doc__ or "").split())
    if percentiles and kind == "rate":
        raise ValueError("percentiles of a 0/1 rate say nothing: use kind 'continuous'")
    metric = Metric(name, fn, unit, over, higher_is_better, kind, description, percentiles)
    METRICS[name] = metric
    return metric


# -- shared per-step quantities ------------------------------------------------------------


def _active(traj: Trajectories) -> np.ndarray:
    """(E, T, N) bool."""
    return np.asarray(traj.active, bool)


def _step_lengths(traj: Trajectories) -> np.ndarray:
    """(E, T, N) distance moved during each active step (m), 0 when inactive."""
    d = np.linalg.norm(np.diff(np.asarray(traj.pos, float), axis=1), axis=-1)
    return np.where(_active(traj), d, 0.0)


def _masked_mean(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(E, N) mean of x (E, T, N) over the steps where mask; NaN where none."""
    n = mask.sum(axis=1)
    total = np.where(mask, x, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def _straight_line(traj: Trajectories) -> np.ndarray:
    """(E, N) straight-line distance from the start to the goal's tolerance disc (m)."""
    d = np.linalg.norm(np.asarray(traj.goal, float) - np.asarray(traj.start, float), axis=-1)
    return np.maximum(d - traj.goal_tolerance, 0.0)


def _kind(traj: Trajectories) -> np.ndarray:
    return np.asarray(traj.collision_kind)


# -- outcome -------------------------------------------------------------------------------


def success(traj: Trajectories) -> np.ndarray:
    """Reached its goal (0/1)."""
    return np.asarray(traj.success, bool).astype(float)


def collision(traj: Trajectories) -> np.ndarray:
    """Collided with anything (0/1)."""
    return (_kind(traj) != 0).astype(float)


def _collision_with(kind: int) -> MetricFn:
    def fn(traj: Trajectories) -> np.ndarray:
        return (_kind(traj) == kind).astype(float)

    note = " (boxes count as walls)" if KIND_NAMES[kind] == "wall" else ""
    fn.__doc__ = f"Collision of kind {KIND_NAMES[kind]!r}{note} (0/1)."
    return fn


def timeout(traj: Trajectories) -> np.ndarray:
    """Neither reached the goal nor collided before the episode ended (0/1)."""
    return (~np.asarray(traj.success, bool) & (_kind(traj) == 0)).astype(float)


def timeout_goal_gap(traj: Trajectories) -> np.ndarray:
    """A timed-out agent's closest approach to its goal's tolerance disc over the
    episode (m; NaN for agents that arrived, collided or never ran). Small values are
    robots that dithered beside their goal, large ones robots held back far from it."""
    d = np.linalg.norm(np.asarray(traj.pos, float) - np.asarray(traj.goal, float)[:, None], axis=-1)
    closest = np.maximum(d.min(axis=1) - traj.goal_tolerance, 0.0)  # (E, N)
    ran = np.asarray(traj.steps) > 0
    return np.where((timeout(traj) > 0) & ran, closest, np.nan)


def no_progress(traj: Trajectories) -> np.ndarray:
    """nav2's progress check failed at some point while the agent was driving: it stayed
    within 0.5 m of one spot for over 10 s (0/1; :class:`jaxnav.deploy.ProgressChecker`,
    the check the ROS nodes warn with). Among timeouts it tells a robot that settled
    from one that dithered or was held back on the move."""
    pos, active = np.asarray(traj.pos, float), _active(traj)
    # still driving at the final position: the agents that timed out
    running = np.concatenate([active, (timeout(traj) > 0)[:, None]], axis=1)  # (E, T+1, N)
    checker, fired = ProgressChecker(), np.zeros(running[:, 0].shape, bool)
    for k in range(pos.shape[1]):
        fired |= checker.check(k * float(traj.dt), pos[:, k], running[:, k])
    return fired.astype(float)


# -- time ----------------------------------------------------------------------------------


def time_to_goal(traj: Trajectories) -> np.ndarray:
    """Time to reach the goal, steps * dt (s)."""
    return np.asarray(traj.steps, float) * float(traj.dt)


def extra_time(traj: Trajectories) -> np.ndarray:
    """Time to goal minus the straight-line time to the goal's tolerance disc at the top
    speed, (|goal - start| - tolerance) / max_v (s)."""
    return time_to_goal(traj) - _straight_line(traj) / np.asarray(traj.max_v, float)


# -- path ----------------------------------------------------------------------------------


def path_length(traj: Trajectories) -> np.ndarray:
    """Distance travelled: sum of |pos[t+1] - pos[t]| over active steps (m)."""
    return _step_lengths(traj).sum(axis=1)


def extra_distance(traj: Trajectories) -> np.ndarray:
    """Path length minus the straight line to the goal's tolerance disc (m)."""
    return path_length(traj) - _straight_line(traj)


def path_ratio_astar(traj: Trajectories) -> np.ndarray:
    """Path length over the shortest static-map path ``traj.shortest`` (NaN where that is
    unknown; may dip below 1 by the goal tolerance)."""
    if traj.shortest is None:
        return np.full((traj.num_episodes, traj.num_agents), np.nan)
    shortest = np.asarray(traj.shortest, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(shortest > 0, path_length(traj) / shortest, np.nan)


def spl(traj: Trajectories) -> np.ndarray:
    """Success weighted by path length, S * l / max(p, l) (Anderson et al. 2018), l the
    shortest path (``traj.shortest`` where finite, else the straight line); 0 on
    failure, 1 for a start already at its goal."""
    straight = _straight_line(traj)
    if traj.shortest is None:
        ref = straight
    else:
        shortest = np.asarray(traj.shortest, float)
        ref = np.where(np.isfinite(shortest), shortest, straight)
    p = path_length(traj)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(ref > 0, ref / np.maximum(p, ref), 1.0)
    return success(traj) * ratio


# -- smoothness ----------------------------------------------------------------------------


def resample_path(points: np.ndarray, ds: float) -> np.ndarray:
    """(K, 2) points every ``ds`` m of arc length along the polyline ``points`` (P, 2),
    from its start (the last partial step is dropped); (0, 2) for a path shorter than
    ``ds``."""
    points = np.asarray(points, float)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=-1)
    keep = np.concatenate([[True], seg > 1e-12])  # repeated points would stall interp
    points, s = points[keep], np.concatenate([[0.0], np.cumsum(seg[seg > 1e-12])])
    if len(points) < 2 or s[-1] < ds:
        return np.zeros((0, 2))
    q = np.arange(int(np.floor(s[-1] / ds + 1e-9)) + 1) * ds
    return np.stack([np.interp(q, s, points[:, 0]), np.interp(q, s, points[:, 1])], -1)


def count_sharp_turns(
    points: np.ndarray,
    ds: float = SHARP_TURN_DS,
    curvature: float = SHARP_TURN_CURVATURE,
    gap: float = SHARP_TURN_GAP,
    min_angle: float = SHARP_TURN_MIN_ANGLE,
) -> int:
    """Number of sharp turns of the polyline ``points`` (P, 2) (m).

    The path is resampled every ``ds`` m of arc length; at each inner sample the signed
    heading change between its two chords over ``ds`` is the curvature (rad/m). Samples
    above ``curvature`` in magnitude group into turns: consecutive ones of one sign, also
    across up to ``gap`` m of straighter samples (a turn drawn with chords longer than
    ``ds`` puts its curvature at the chord ends only), while a sign change starts a new
    turn (each corner of a zig-zag counts). A turn counts if its total heading change is
    at least ``min_angle`` rad, so wobbles of a few degrees do not.
    """
    q = resample_path(points, ds)
    if len(q) < 3:
        return 0
    heading = np.arctan2(*np.diff(q, axis=0)[:, ::-1].T)  # (K-1,) chord headings
    dh = (np.diff(heading) + np.pi) % (2.0 * np.pi) - np.pi  # (K-2,) wrapped turns
    sharp = np.flatnonzero(np.abs(dh) / ds > curvature)
    totals: list[float] = []  # heading change of each candidate turn (rad)
    prev = -1
    for i in sharp:
        if totals and np.sign(dh[i]) == np.sign(dh[prev]) and (i - prev - 1) * ds <= gap:
            totals[-1] += dh[i]
        else:
            totals.append(dh[i])
        prev = i
    return int(sum(abs(t) >= min_angle for t in totals))


def _agent_paths(traj: Trajectories):
    """Yields ``(e, n, points)``: the positions (P, 2) of each agent over its active
    steps (start included)."""
    pos = np.asarray(traj.pos, float)
    active = _active(traj)
    for e in range(traj.num_episodes):
        for n in range(traj.num_agents):
            steps = np.flatnonzero(active[e, :, n])
            if len(steps):
                yield e, n, pos[e, : steps[-1] + 2, n]


def sharp_turns_per_10m(traj: Trajectories) -> np.ndarray:
    """Sharp turns (see :func:`count_sharp_turns`) per 10 m of path; NaN on paths under
    ``MIN_RATE_PATH`` m."""
    out = np.full((traj.num_episodes, traj.num_agents), np.nan)
    length = path_length(traj)
    for e, n, points in _agent_paths(traj):
        if length[e, n] >= MIN_RATE_PATH:
            out[e, n] = 10.0 * count_sharp_turns(points) / length[e, n]
    return out


def velocity_fluctuation(traj: Trajectories) -> np.ndarray:
    """Coefficient of variation std/mean of the speed |vel| over active steps (includes
    starting and stopping; NaN with under 2 steps or no motion)."""
    active = _active(traj)
    speed = np.linalg.norm(np.asarray(traj.vel, float), axis=-1)
    mean = _masked_mean(speed, active)
    var = _masked_mean((speed - np.nan_to_num(mean)[:, None, :]) ** 2, active)
    ok = (active.sum(axis=1) >= 2) & (mean > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ok, np.sqrt(var) / np.where(ok, mean, 1.0), np.nan)


def mean_abs_jerk(traj: Trajectories) -> np.ndarray:
    """Mean |third difference of position| / dt^3 over windows of 3 consecutive active
    steps (m/s^3; vector jerk, turning included); NaN with under 3 active steps."""
    pos = np.asarray(traj.pos, float)
    d3 = np.diff(pos, n=3, axis=1)  # (E, T-2, N, 2)
    jerk = np.linalg.norm(d3, axis=-1) / float(traj.dt) ** 3
    a = _active(traj)
    window = a[:, :-2] & a[:, 1:-1] & a[:, 2:]
    return _masked_mean(jerk, window)


# -- safety --------------------------------------------------------------------------------


def min_clearance(traj: Trajectories) -> np.ndarray:
    """Least gap from the disc edge to any obstacle, bound or disc over active steps (m;
    negative: overlap)."""
    active = _active(traj)
    c = np.where(active, np.asarray(traj.clearance, float), np.inf).min(axis=1)
    return np.where(active.any(axis=1), c, np.nan)


def near_miss_frames(traj: Trajectories) -> np.ndarray:
    """Active steps with the nearest lidar return under ``NEAR_MISS_RANGE`` (count)."""
    close = np.asarray(traj.lidar_min, float) < NEAR_MISS_RANGE
    return (close & _active(traj)).sum(axis=1).astype(float)


def near_miss_rate(traj: Trajectories) -> np.ndarray:
    """Fraction of active steps with a near miss (see :func:`near_miss_frames`)."""
    close = (np.asarray(traj.lidar_min, float) < NEAR_MISS_RANGE).astype(float)
    return _masked_mean(close, _active(traj))


def discomfort(traj: Trajectories) -> np.ndarray:
    """Fraction of active steps closer than ``DISCOMFORT_GAP`` to another robot or a
    pedestrian (edge to edge)."""
    close = (np.asarray(traj.agent_gap, float) < DISCOMFORT_GAP).astype(float)
    return _masked_mean(close, _active(traj))


def _register_builtins() -> None:
    reg = register_metric
    reg("success", success, "fraction", higher_is_better=True, kind="rate")
    reg("collision", collision, "fraction", kind="rate")
    for k, kind_name in enumerate(KIND_NAMES):
        if k:
            reg(f"collision/{kind_name}", _collision_with(k), "fraction", kind="rate")
    reg("timeout", timeout, "fraction", kind="rate")
    stuck_doc = "GA3C-CADRL's 'stuck': a timeout (0/1)."
    reg("stuck", timeout, "fraction", kind="rate", description=stuck_doc)
    reg("timeout_goal_gap", timeout_goal_gap, "m", percentiles=True)
    reg("no_progress", no_progress, "fraction", kind="rate")
    reg("time_to_goal", time_to_goal, "s", over="success", kind="time")
    reg("extra_time", extra_time, "s", over="success", kind="time")
    reg("path_length", path_length, "m", over="success")
    reg("extra_distance", extra_distance, "m", over="success")
    reg("path_ratio_astar", path_ratio_astar, "ratio", over="success")
    reg("spl", spl, "fraction", higher_is_better=True)
    reg("sharp_turns_per_10m", sharp_turns_per_10m, "1/10m")
    reg("velocity_fluctuation", velocity_fluctuation, "ratio")
    reg("mean_abs_jerk", mean_abs_jerk, "m/s^3")
    reg("min_clearance", min_clearance, "m", higher_is_better=True)
    reg("near_miss_frames", near_miss_frames, "steps")
    reg("near_miss_rate", near_miss_rate, "fraction")
    reg("discomfort", discomfort, "fraction")


_register_builtins()


def episode_metrics(traj: Trajectories, names: list[str] | None = None) -> dict[str, np.ndarray]:
    """Every registered metric (or those in ``names``) of every agent-episode.

    Returns:
        ``{name: (E, N) float}``, NaN where undefined or outside the metric's ``over``.
    """
    names = list(METRICS) if names is None else names
    unknown = [n for n in names if n not in METRICS]
    if unknown:
        raise KeyError(f"unknown metrics {unknown}; registered: {sorted(METRICS)}")
    return {n: METRICS[n].compute(traj) for n in names}


# -- aggregation ---------------------------------------------------------------------------


def wilson_interval(p: float, n: float, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``p`` observed over ``n`` (possibly an
    effective, non-integer sample size) trials; (nan, nan) for n <= 0."""
    if n <= 0:
        return math.nan, math.nan
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(max(p * (1 - p) / n + z2 / (4 * n * n), 0.0))
    return max(centre - half, 0.0), min(centre + half, 1.0)


def _clustered_variance(values: np.ndarray) -> tuple[float, float, int, int]:
    """Variance of the mean of the non-NaN entries of ``values`` (E, N), clustered by
    episode (row), and treating entries as independent.

    Returns:
        ``(var_clustered, var_independent, n, clusters)``; the clustered one is NaN
        with under 2 episodes, the independent one with under 2 values. Both use the
        small-sample factor (G/(G-1), n/(n-1)), so they agree for one agent per episode.
    """
    ok = np.isfinite(values)
    n = int(ok.sum())
    if n == 0:
        return math.nan, math.nan, 0, 0
    mean = values[ok].mean()
    r = np.where(ok, values - mean, 0.0)
    clusters = int(ok.any(axis=1).sum())
    sum_sq = float((r * r).sum())
    var_ind = sum_sq / (n * (n - 1)) if n >= 2 else math.nan
    g_tot = r.sum(axis=1)
    var_cl = math.nan
    if clusters >= 2:
        var_cl = clusters / (clusters - 1) * float((g_tot * g_tot).sum()) / n**2
    return var_cl, var_ind, n, clusters


def _rate_summary(values: np.ndarray) -> dict[str, float]:
    var_cl, var_ind, n, clusters = _clustered_variance(values)
    if n == 0:
        return {"mean": math.nan, "ci_low": math.nan, "ci_high": math.nan, "n": 0, "n_eff": 0.0}
    p = float(np.nanmean(values))
    # design effect of the episode clustering; never below 1 (a noisy estimate should not
    # make the interval narrower than the independent one)
    deff = 1.0
    if clusters >= 2 and var_ind > 0:
        deff = max(var_cl / var_ind, 1.0)
    n_eff = n / deff
    lo, hi = wilson_interval(p, n_eff)
    return {"mean": p, "ci_low": lo, "ci_high": hi, "n": n, "n_eff": n_eff}


def _continuous_summary(values: np.ndarray, percentiles: bool) -> dict[str, float]:
    var_cl, var_ind, n, clusters = _clustered_variance(values)
    out: dict[str, float] = {"mean": math.nan, "ci_low": math.nan, "ci_high": math.nan}
    out["n"] = n
    if n:
        mean = float(np.nanmean(values))
        var = var_cl if clusters >= 2 else var_ind
        half = Z95 * math.sqrt(var) if np.isfinite(var) else math.nan
        out.update(mean=mean, ci_low=mean - half, ci_high=mean + half)
        out["n_eff"] = n * var_ind / var_cl if clusters >= 2 and var_cl > 0 else float(n)
    else:
        out["n_eff"] = 0.0
    if percentiles:
        finite = values[np.isfinite(values)]
        for q in (50, 75, 90):
            out[f"p{q}"] = float(np.percentile(finite, q)) if len(finite) else math.nan
    return out


def aggregate(
    values: Mapping[str, np.ndarray], traj: Trajectories | None = None
) -> dict[str, dict[str, float]]:
    """Mean and 95 % confidence interval of each metric over its non-NaN agent-episodes.

    Rates (``kind="rate"``): Wilson score interval; continuous metrics: normal interval
    of the mean; time metrics (and others registered with ``percentiles``) also their
    50/75/90th percentiles. Intervals are clustered
    by episode (see the module docstring). Names not in the registry are treated as
    continuous.

    Args:
        values: ``{name: (E, N)}`` from :func:`episode_metrics`.
        traj: the episodes they came from (only used to check the shapes).

    Returns:
        ``{name: {"mean", "ci_low", "ci_high", "n", "n_eff"[, "p50", "p75", "p90"]}}``
        (Python floats; ``n`` the agent-episodes counted, ``n_eff`` the effective sample
        size after clustering).
    """
    out: dict[str, dict[str, float]] = {}
    for name, v in values.items():
        v = np.asarray(v, float)
        if traj is not None and v.shape != (traj.num_episodes, traj.num_agents):
            raise ValueError(f"{name}: shape {v.shape} does not match the trajectories")
        metric = METRICS.get(name)
        if metric is not None and metric.kind == "rate":
            out[name] = _rate_summary(v)
        else:
            pct = metric is not None and (metric.percentiles or metric.kind == "time")
            out[name] = _continuous_summary(v, percentiles=pct)
    return out


def failures_summary(agg: Mapping[str, Mapping[str, float]]) -> str:
    """GA3C-CADRL's summary line, e.g. ``"3.2% failures (2.0% collisions / 1.2% stuck)"``
    (failures = 1 - success; needs ``success``, ``collision`` and ``stuck``)."""
    fail = 100.0 * (1.0 - agg["success"]["mean"])
    coll = 100.0 * agg["collision"]["mean"]
    stuck = 100.0 * agg["stuck"]["mean"]
    return f"{fail:.1f}% failures ({coll:.1f}% collisions / {stuck:.1f}% stuck)"


def _check(
    value: float | None, threshold: float, passes: Callable[[float], bool]
) -> dict[str, Any]:
    """One acceptance entry: ``pass`` is ``"n/a"`` where the value is unavailable."""
    if value is None or not np.isfinite(value):
        return {"value": None, "threshold": threshold, "pass": "n/a"}
    return {"value": float(value), "threshold": threshold, "pass": bool(passes(float(value)))}


def field_acceptance(
    agg: Mapping[str, Mapping[str, float]], robust_delta: float | None = None
) -> dict[str, dict[str, Any]]:
    """The field acceptance block: each check's value, threshold and pass (True, False or
    ``"n/a"`` where the value is unavailable).

    Checks (on the aggregated means):
        ``path_vs_astar``: path_ratio_astar <= 1.15 (n/a without A* lengths);
        ``sharp_turns``: sharp_turns_per_10m < 8;
        ``velocity_fluctuation``: < 0.25;
        ``collisions``: the collision rate is exactly 0;
        ``robust_success``: the success drop under sensor drift < 0.05 (5 points).

    Args:
        agg: from :func:`aggregate`.
        robust_delta: nominal success rate minus the success rate under sensor drift
            (a fraction: 0.03 is 3 points); None: n/a.
    """

    def mean(name: str) -> float | None:
        entry = agg.get(name)
        return None if entry is None or not entry.get("n") else entry["mean"]

    return {
        "path_vs_astar": _check(
            mean("path_ratio_astar"), MAX_PATH_RATIO, lambda v: v <= MAX_PATH_RATIO
        ),
        "sharp_turns": _check(
            mean("sharp_turns_per_10m"),
            MAX_SHARP_TURNS_PER_10M,
            lambda v: v < MAX_SHARP_TURNS_PER_10M,
        ),
        "velocity_fluctuation": _check(
            mean("velocity_fluctuation"),
            MAX_VELOCITY_FLUCTUATION,
            lambda v: v < MAX_VELOCITY_FLUCTUATION,
        ),
        "collisions": _check(mean("collision"), 0.0, lambda v: v == 0.0),
        "robust_success": _check(
            robust_delta, MAX_ROBUST_SUCCESS_DROP, lambda v: v < MAX_ROBUST_SUCCESS_DROP
        ),
    }
