"""The velocity filter's settings and cost (RESULTS "Pretrained policies", round 15).

    python benchmarks/velocity_filter.py                         # the round-15 sweep
    python benchmarks/velocity_filter.py --suites crowd-10 --specs none 1.0:0.05:0.5
    python benchmarks/velocity_filter.py --cost-only

The sweep evaluates one policy (default the shipped ``multirobot-anyn``) on each suite
with each filter setting ``HORIZON:MARGIN:WALL_HORIZON`` (s, m, s; ``none`` for the bare
network; a trailing ``:r`` for the reciprocal check, RESULTS round 16). It uses
``--seed 1`` by default: other worlds than the frozen ones the card reports, so the
setting is not chosen on the worlds it is judged on. It prints a Markdown table of
success / collision / 90th-percentile extra time (s) per robot-episode (perfect sensors,
``env.dynamics=cadrl``), then the setting the collision-first rule (:func:`choose_safe`,
fixed in RESULTS round 17) picks against the first one given (the shipped setting).

The cost rows time the filter: jitted ``filter_velocity`` alone on ``--worlds`` x 10
observations of the policy's layout, compile time apart from the steady state (median
of 20 calls); and the robot side, ``Policy.act`` on one observation with NumPy, with
and without the filter (mean of 500 calls).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

SUITES = "crossing-4,crossing-10,circle-20,crowd-10,crowd-20"
SPECS = ["none", "1.0:0.05:0.5", "0.75:0.05:0.5", "1.0:0.1:0.5", "1.0:0.05:0.3", "1.25:0.03:0.4"]


def parse_spec(text: str):
    """``none`` or ``HORIZON:MARGIN:WALL_HORIZON[:r]`` -> a FilterSpec (None for none;
    ``:r`` the reciprocal check)."""
    from jaxnav.deploy.velocity_filter import parse_choice

    return parse_choice("off" if text == "none" else text)


def evaluate_cadrl(loaded, suite: str, episodes: int, seed: int) -> tuple[float, float, float]:
    """(success, collision, p90 extra time s) per robot-episode of ``loaded`` on one
    suite, CADRL robots with perfect sensors (the settings sweeps' evaluation, here and
    in benchmarks/goal_frame.py)."""
    import numpy as np

    from jaxnav.config import SensorConfig
    from jaxnav.eval.evaluate import evaluate_suite
    from jaxnav.eval.suites import get_suite

    res = evaluate_suite(
        loaded,
        get_suite(suite),
        episodes,
        seed,
        overrides={"dynamics": "cadrl"},
        astar=False,
        keep_paths=0,
        sensors=SensorConfig(),
    )
    extra = np.asarray(res.metrics["extra_time"], float).ravel()
    extra = extra[np.isfinite(extra)]
    p90 = float(np.percentile(extra, 90)) if extra.size else float("nan")
    return res.aggregate["success"]["mean"], res.aggregate["collision"]["mean"], p90


def sweep_rows(
    variants: dict, suites: list[str], episodes: int, seed: int, label: str
) -> dict[str, list[tuple[float, float]]]:
    """Evaluate each of ``variants`` {row label: Loaded} on each suite
    (:func:`evaluate_cadrl`), printing a Markdown table (success / collision / p90 extra
    time s per suite, and the seconds each row took; ``label`` heads the first column).
    Returns {row label: [(success, p90, collision) per suite]} (for
    benchmarks/goal_frame.py's ``choose`` and :func:`choose_safe`)."""
    print(f"| {label} | {' | '.join(suites)} | s |")
    print(f"| --- |{' ---: |' * (len(suites) + 1)}")
    rows: dict[str, list[tuple[float, float, float]]] = {}
    for text, loaded in variants.items():
        cells, rows[text], t0 = [], [], time.perf_counter()
        for name in suites:
            success, collision, p90 = evaluate_cadrl(loaded, name, episodes, seed)
            cells.append(f"{success:.3f} / {collision:.3f} / {p90:.1f}")
            rows[text].append((success, p90, collision))
        print(f"| {text} | {' | '.join(cells)} | {time.perf_counter() - t0:.0f} |", flush=True)
    return rows


SAFE_SLACK = 0.002  # mean collision rate a setting may add over the first row's
SAFE_TIE = 0.005  # success within half a point of the best is a tie, broken by p90


def choose_safe(rows: dict[str, list[tuple[float, float, float]]], among=None) -> str:
    """The choice of ``rows`` {setting: [(success, p90 s, collision) per suite]} by the
    collision-first rule (fixed in RESULTS round 17, before its sweep ran): only the
    settings whose mean collision rate is at most the first row's (the shipped setting)
    plus :data:`SAFE_SLACK`; among them the highest mean success; among those within
    :data:`SAFE_TIE` of it, the lowest mean p90. ``among``: the settings that may be
    chosen (default all; the first row stays the reference either way)."""
    import numpy as np

    mean = lambda v, i: float(np.nanmean([r[i] for r in v]))
    first = next(iter(rows))
    candidates = rows if among is None else among
    safe = [k for k in candidates if mean(rows[k], 2) <= mean(rows[first], 2) + SAFE_SLACK]
    best = max(mean(rows[k], 0) for k in safe)
    tied = [k for k in safe if mean(rows[k], 0) >= best - SAFE_TIE]
    return min(tied, key=lambda k: mean(rows[k], 1))


def sweep(policy: str, suites: list[str], specs: list[str], episodes: int, seed: int) -> None:
    from jaxnav.eval.controller import load_controller

    base = load_controller(policy=policy)
    variants = {t: dataclasses.replace(base, velocity_filter=parse_spec(t)) for t in specs}
    rows = sweep_rows(variants, suites, episodes, seed, "horizon s : margin m : wall horizon s")
    print(f"\nchosen (collision-first, against the first row): {choose_safe(rows)}")


def cost(policy: str, worlds: int) -> None:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxnav.deploy import load_policy
    from jaxnav.deploy.velocity_filter import FilterSpec, filter_velocity

    meta = load_policy(policy).meta
    o = meta["observation"]
    n = worlds * 10
    rng = np.random.default_rng(0)
    obs = rng.uniform(0.0, 1.0, (n, o["size"])).astype(np.float32)
    slots = obs[:, o["slices"]["neighbors"][0] :].reshape(n, -1, 6)
    slots[..., :2] = rng.uniform(-3.0, 3.0, slots[..., :2].shape)
    slots[..., 5] = 1.0
    act = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
    angles = o["lidar_angle_min"] + o["lidar_angle_increment"] * np.arange(o["num_beams"])
    run = jax.jit(
        lambda x, a: filter_velocity(
            x,
            a,
            o["slices"],
            jnp.asarray(angles, jnp.float32),
            o["lidar_max_range"],
            FilterSpec(),
            jnp,
        )
    )
    x, a = jnp.asarray(obs), jnp.asarray(act)
    t0 = time.perf_counter()
    jax.block_until_ready(run(x, a))
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(20):
        t0 = time.perf_counter()
        jax.block_until_ready(run(x, a))
        times.append(time.perf_counter() - t0)
    step = statistics.median(times)
    k = (o["size"] - o["slices"]["neighbors"][0]) // 6
    print(
        f"filter_velocity on {n} observations ({worlds} worlds x 10 robots, {k} neighbour "
        f"slots, {o['num_beams']} beams): compile {compile_s:.2f} s, "
        f"{step * 1e3:.2f} ms per call, {n / step:,.0f} robot-steps/s"
    )
    pol = load_policy(policy)
    for label, fn in (("raw_action", pol.raw_action), ("act", pol.act)):
        fn(obs[0])
        t0 = time.perf_counter()
        for _ in range(500):
            fn(obs[0])
        per = (time.perf_counter() - t0) / 500
        print(f"NumPy, one observation, Policy.{label}: {per * 1e3:.3f} ms per tick")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="multirobot-anyn")
    ap.add_argument("--suites", default=SUITES)
    ap.add_argument("--specs", nargs="+", default=SPECS)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--worlds", type=int, default=1000)
    ap.add_argument("--cost-only", action="store_true")
    args = ap.parse_args()
    cost(args.policy, args.worlds)
    if not args.cost_only:
        sweep(args.policy, args.suites.split(","), args.specs, args.episodes, args.seed)


if __name__ == "__main__":
    main()
