"""``python -m jaxnav.eval``: controllers x suites, tables, eval.json, report.md, pictures.

    python -m jaxnav.eval policy=RUN_DIR|PATH/policy.npz[,...] | baseline=NAME[,...] \\
        suite=NAME[,NAME...] [episodes=N] [seed=S] [out=DIR] [robustness=true] [gif=K] \\
        [embedding=pca|tsne|none] [probe=true] [astar=true] [ceiling=false] \\
        [checkpoint=latest|best|STEP] \\
        [replay=failures.npz] [sensors=policy|perfect] [velocity_filter=policy|on|off|H:M:W] \\
        [goal_frame=policy|off|DEGREES] [open_space=policy|off|on|H[:M[:DETOUR[:NEAR[:ROT]]]]] \\
        [route=off|policy|astar[:LOOKAHEAD[:INFLATE[:CLEAR[:ROTATE[:DEVIATION[:PURSUE]]]]]]] \\
        [dodge=off|on|HORIZON[:SWITCH][,KEY=VALUE...]] \\
        [env.section.key=value ...]

``policy`` and ``baseline`` may both be given (comma-separated lists): every controller
runs every suite on the same worlds, side by side. ``env.*`` overrides apply to every
suite's env last (e.g. ``env.dynamics=holonomic`` for a baseline). ``replay`` runs the
failed cases of an earlier evaluation instead of suites. ``sensors=perfect`` runs a
policy trained with the realism wrappers on perfect sensors (the default, ``policy``,
keeps the sensors it trained with; ``robustness=true`` always starts from perfect ones).
``replay`` runs each failed case in the env it was saved with: ``env.*`` overrides and
``sensors`` do not apply to it. ``velocity_filter``: ``policy`` (the default) passes a
policy's actions through the safety filter its policy.json names (as the robot side
does), ``off`` evaluates the bare network, ``on`` puts the default filter
(:mod:`jaxnav.deploy.velocity_filter`) behind every controller, baselines included
(``HORIZON:MARGIN:WALL_HORIZON[:r]``, s, m, s: that filter).
``goal_frame``: ``policy`` (the default) runs a policy's network in the goal frame its
policy.json names (:mod:`jaxnav.deploy.goal_frame`), ``off`` in the robot's own frame,
``DEGREES`` in the goal frame of that bearing; it applies to trained policies only (the
baselines plan in the world frame). ``open_space``: ``policy`` (the default) applies the
open-space rule its policy.json names (:mod:`jaxnav.deploy.open_space`: straight to the
goal where the way is clear; a diff drive turns towards it and follows the pursuit arc),
``off`` runs the network everywhere, ``on`` or ``HORIZON[:MARGIN[:DETOUR[:NEAR[:ROTATE]]]]``
(s, m, degrees, m, degrees) that rule; trained policies only. Inside a route it steers to
the carrot.
``route``: ``off`` (the default) lets every controller steer to its goal itself;
``policy`` follows a plan with the setting a policy's policy.json names (``route``: the
one its evaluation chose; off for baselines and policies without one);
``astar[:LOOKAHEAD[:INFLATE[:CLEAR[:ROTATE[:DEVIATION[:PURSUE]]]]]]`` plans each robot's shortest
path on the static map before the episode (obstacles inflated by its radius plus INFLATE
m) and gives every controller, baselines included, the carrot LOOKAHEAD m ahead on it as
its goal, the way to it CLEAR m of the scan beyond the radius (default INFLATE / 2) and
within DEVIATION m of the plan (default inf: unchecked); a diff-drive robot with
continuous actions turns in place to a carrot more than ROTATE degrees off its heading
(default inf: never) and follows the pursuit arc to a carrot whose way is clear, turning
first beyond PURSUE degrees (default inf: never)
(:mod:`jaxnav.deploy.route`: a global planner in front of a local one).
``dodge``: ``off`` (the default) or ``on`` / ``HORIZON[:SWITCH]`` (s) puts the
predictive dodge (:mod:`jaxnav.deploy.dodge`) behind every diff-drive controller with
continuous actions: where its command, held, would meet a moving disc (tracked
perfectly from the world's state) within HORIZON, a sampled two-part sequence replaces
it; ``,KEY=VALUE`` pairs after it set other :class:`~jaxnav.deploy.dodge.DodgeSpec`
fields (``dodge=on,vel_error=0.05``).
``ceiling=true`` bounds, on each suite whose pedestrians ignore the robot (``stage4``,
``replay``), the success any controller within the robot's limits could reach
(:mod:`jaxnav.eval.feasibility`; about 0.1 s per stage4 episode, 1 s per replay one),
beside each controller's.
"""

from __future__ import annotations

import shlex
import time
from pathlib import Path

from jaxnav.cli import int_option, split_args
from jaxnav.config import ConfigError

# embeddings: the observation every this many steps (1 s at the default dt of 0.2 s)
OBS_EVERY = 5
OPTIONS = {
    "policy": "",
    "baseline": "",
    "suite": "",
    "episodes": "",
    "seed": "0",
    "out": "",
    "robustness": "false",
    "gif": "0",
    "embedding": "pca",
    "probe": "true",
    "astar": "true",
    "ceiling": "false",
    "checkpoint": "latest",
    "replay": "",
    "sensors": "policy",
    "velocity_filter": "policy",
    "goal_frame": "policy",
    "open_space": "policy",
    "route": "off",
    "dodge": "off",
}


def _bool(opts: dict, key: str) -> bool:
    if opts[key] not in ("true", "false"):
        raise ConfigError(key, f"expected true or false, got {opts[key]!r}")
    return opts[key] == "true"


def _env_overrides(rest: list[str]) -> dict:
    """Nested env mapping from ``env.a.b=value`` arguments (checked when a suite's env
    config is built)."""
    for arg in rest:
        if not arg.startswith("env."):
            known = ", ".join(OPTIONS)
            raise ConfigError(arg.split("=")[0], f"unknown option (options: {known}; or env.*)")
    if not rest:
        return {}
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    try:
        data = OmegaConf.to_container(OmegaConf.from_dotlist(rest))
    except OmegaConfBaseException as e:
        raise ConfigError("env", f"cannot parse overrides: {e}".splitlines()[0]) from None
    return data["env"]


def with_filter(loaded, choice: str):
    """``loaded`` with the velocity filter of ``velocity_filter=choice``
    (policy|on|off|HORIZON:MARGIN:WALL_HORIZON[:r]); a changed filter shows in its table
    label (``+filter``, ``+filter0.75:0.05:0.5``, ``-filter``)."""
    import dataclasses

    from jaxnav.deploy.velocity_filter import parse_choice

    if choice == "policy":
        return loaded
    try:
        spec = parse_choice(choice)
    except ValueError as e:
        raise ConfigError("velocity_filter", f"{e} (or policy)") from None
    if spec == loaded.velocity_filter:
        return loaded
    tag = "-filter" if spec is None else "+filter" if choice == "on" else f"+filter{choice}"
    return dataclasses.replace(loaded, name=loaded.name + tag, velocity_filter=spec)


def with_goal_frame(loaded, choice: str):
    """``loaded`` with the goal frame of ``goal_frame=choice`` (policy|off|DEGREES), for
    trained policies (a baseline is returned as it is); a changed frame shows in its
    table label (``+frame30``, ``-frame``)."""
    import dataclasses
    import math

    from jaxnav.deploy.goal_frame import parse_bearing

    if choice == "policy" or loaded.source == "baseline":
        return loaded
    bearing = None
    if choice != "off":
        try:
            bearing = math.radians(parse_bearing(choice))
        except ValueError:
            raise ConfigError(
                "goal_frame", f"expected policy, off or a bearing in degrees, got {choice!r}"
            ) from None
    if bearing == loaded.goal_frame:
        return loaded
    tag = f"+frame{float(choice):g}" if bearing is not None else "-frame"
    return dataclasses.replace(loaded, name=loaded.name + tag, goal_frame=bearing)


def with_open_space(loaded, choice: str):
    """``loaded`` with the open-space rule of ``open_space=choice``
    (policy|off|on|HORIZON[:MARGIN[:DETOUR[:NEAR[:ROTATE]]]]), for trained policies (a baseline is
    returned as it is); a changed rule shows in its table label (``+open``,
    ``+open3:0.1``, ``-open``)."""
    import dataclasses

    from jaxnav.deploy.open_space import parse_choice

    if choice == "policy" or loaded.source == "baseline":
        return loaded
    try:
        rule = parse_choice(choice)
    except ValueError as e:
        raise ConfigError("open_space", f"{e} (or policy)") from None
    if rule == loaded.open_space:
        return loaded
    tag = "-open" if rule is None else "+open" if choice == "on" else f"+open{choice}"
    return dataclasses.replace(loaded, name=loaded.name + tag, open_space=rule)


def with_route(loaded, choice: str):
    """``loaded`` following the route of ``route=choice`` (off, policy: its policy.json's
    ``route`` setting, off without one, or astar[:LOOKAHEAD[:INFLATE[:CLEAR[:ROTATE[:
    DEVIATION]]]]]), baselines included; a route shows in its table label (``+astar``,
    ``+astar:2:0.2:0.1:90``, ``+route`` for the policy's own)."""
    import dataclasses

    from jaxnav.deploy.route import parse_choice

    if choice == "policy":
        spec = loaded.policy_route
        tag = "+route"
    else:
        try:
            spec = parse_choice(choice)
        except ValueError as e:
            raise ConfigError("route", f"{e} (or policy)") from None
        tag = "+astar" if choice == "astar" else f"+{choice}"
    if spec == loaded.route:
        return loaded
    return dataclasses.replace(loaded, name=loaded.name + ("" if spec is None else tag), route=spec)


def with_dodge(loaded, choice: str):
    """``loaded`` behind the dodge of ``dodge=choice`` (off|on|HORIZON[:SWITCH], then
    ``,KEY=VALUE``); it shows in the table label (``+dodge``, ``+dodge2:0.6``,
    ``+dodge,steady=0.5``)."""
    import dataclasses

    from jaxnav.deploy.dodge import parse_choice

    try:
        spec = parse_choice(choice)
    except ValueError as e:
        raise ConfigError("dodge", str(e)) from None
    if spec is None:
        return loaded
    tag = "+dodge" + choice.removeprefix("on")
    return dataclasses.replace(loaded, name=loaded.name + tag, dodge=spec)


def main(argv: list[str]) -> int:
    opts, rest = split_args(argv, OPTIONS)
    overrides = _env_overrides(rest)
    if opts["sensors"] not in ("policy", "perfect"):
        raise ConfigError("sensors", f"expected policy or perfect, got {opts['sensors']!r}")
    if opts["sensors"] == "perfect":
        from jaxnav.config import SensorConfig, to_dict

        overrides = {
            **overrides,
            "sensors": {**to_dict(SensorConfig()), **overrides.get("sensors", {})},
        }
    episodes = None
    if opts["episodes"]:
        episodes = int_option(opts, "episodes")
        if episodes < 1:
            raise ConfigError("episodes", f"must be >= 1, got {episodes}")
    seed = int_option(opts, "seed")
    gif = int_option(opts, "gif")
    if gif < 0:
        raise ConfigError("gif", f"must be >= 0, got {gif}")
    if opts["embedding"] not in ("pca", "tsne", "none"):
        raise ConfigError("embedding", f"expected pca, tsne or none, got {opts['embedding']!r}")
    flags = {k: _bool(opts, k) for k in ("robustness", "probe", "astar", "ceiling")}
    if bool(opts["suite"]) == bool(opts["replay"]):
        raise ConfigError("suite", "give suite=NAME[,NAME...] (or replay=failures.npz)")

    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.failures import load_failures
    from jaxnav.eval.suites import get_suite

    # everything named is checked before anything runs
    groups = load_failures(opts["replay"]) if opts["replay"] else []
    suites = [get_suite(s.strip()) for s in opts["suite"].split(",") if s.strip()]
    names = [("policy", p) for p in opts["policy"].split(",") if p]
    names += [("baseline", b) for b in opts["baseline"].split(",") if b]
    if not names:
        raise ConfigError("policy", "give policy=RUN_DIR|PATH/policy.npz or baseline=NAME")
    controllers = [
        load_controller(**{kind: name}, checkpoint=opts["checkpoint"]) for kind, name in names
    ]
    controllers = [
        with_dodge(
            with_route(
                with_open_space(
                    with_goal_frame(with_filter(c, opts["velocity_filter"]), opts["goal_frame"]),
                    opts["open_space"],
                ),
                opts["route"],
            ),
            opts["dodge"],
        )
        for c in controllers
    ]
    out = Path(opts["out"] or f"evals/{time.strftime('%Y%m%d-%H%M%S')}")
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m jaxnav.eval " + " ".join(shlex.quote(a) for a in argv)
    return run(
        controllers, suites, groups, out, episodes, seed, overrides, gif, opts, flags, command
    )


def run(controllers, suites, groups, out, episodes, seed, overrides, gif, opts, flags, command):
    """Evaluate, then write the tables, files and pictures (see the module docstring)."""
    import numpy as np

    from jaxnav.eval import pictures
    from jaxnav.eval.evaluate import evaluate_config, evaluate_suite, probe, robustness
    from jaxnav.eval.failures import FailureGroup, failed_mask, save_failures, select
    from jaxnav.eval.report import console_table, result_record, write_json, write_markdown

    embed = opts["embedding"] != "none"
    records, failed, pics, rows, ceilings = [], [], {}, [], {}
    for loaded in controllers:
        jobs = [(s.name, s) for s in suites] + [(f"{g.suite}@replay", g) for g in groups]
        for name, job in jobs:
            obs_every = OBS_EVERY if embed and loaded.obs_size is not None else 0
            if isinstance(job, FailureGroup):
                res = evaluate_config(
                    loaded,
                    job.env,
                    np.asarray(job.keys),
                    name,
                    job.version,
                    flags["astar"],
                    batch=job.batch,
                )
            else:
                res = evaluate_suite(
                    loaded, job, episodes, seed, overrides, flags["astar"], obs_every=obs_every
                )
            extra = {}
            if flags["robustness"] and not isinstance(job, FailureGroup):
                extra["robustness"] = robustness(loaded, job, episodes, seed, overrides)
            if flags["probe"] and loaded.obs_size is not None:
                found = probe(loaded, res.env, res.traj, res.keys)
                if found is not None:
                    extra["vulnerability"] = found
            if flags["ceiling"]:
                found = _ceiling(res, ceilings)
                if found is not None:
                    extra["ceiling"] = found
            rec = result_record(res, extra)
            records.append(rec)
            rows.append({"controller": loaded.name, "suite": name, **_family(job), **res.aggregate})
            bad = np.flatnonzero(failed_mask(res.traj.success))
            if bad.size and not isinstance(job, FailureGroup):
                failed.append(
                    FailureGroup(
                        name,
                        res.version,
                        res.env,
                        np.asarray([loaded.name] * bad.size),
                        bad,
                        res.keys[bad],
                        select(res.initial, bad),
                        res.traj.num_episodes,
                    )
                )
            stem = f"{_slug(loaded.name)}_{_slug(name)}"
            files = [
                pictures.plot_trajectories(
                    res.traj,
                    out / f"traj_{stem}.png",
                    title=f"{loaded.name} on {name}",
                    astar_paths=res.astar_paths,
                    goal_tolerance=res.env.goal_tolerance,
                )
            ]
            for e in range(min(gif, res.traj.num_episodes)):
                files.append(pictures.save_gif(res.traj, e, out / f"episode_{stem}_{e}.gif"))
            if embed and res.traj.obs is not None:
                files.append(_embedding(res.traj, out / f"embedding_{stem}.png", opts))
            pics[f"{loaded.name} on {name}"] = [str(f) for f in files]
            print(console_table([rec]).splitlines()[-1], flush=True)
            if "ceiling" in extra:
                c = extra["ceiling"]
                print(
                    f"  {name}: success ceiling {c['success']:.3f} for any controller within "
                    f"this robot's limits (trapped {c['trapped']:.3f}, too far "
                    f"{c['too_far']:.3f})",
                    flush=True,
                )
    if len(rows) > 0:
        chart = pictures.plot_comparison(rows, out / "comparison.png", "controllers side by side")
        pics = {"comparison": [str(chart)], **pics}
    meta = {
        "command": command,
        "seed": seed,
        "controllers": [{"name": c.name, "source": c.source} for c in controllers],
        "suites": [s.name for s in suites] + [g.suite for g in groups],
    }
    if failed:
        save_failures(out / "failures.npz", failed)
    print()
    print(console_table(records))
    write_json(out / "eval.json", records, meta)
    write_markdown(out / "report.md", records, meta, pics)
    print(
        f"\nwrote {out / 'eval.json'}, {out / 'report.md'}"
        + (
            f", {out / 'failures.npz'} ({sum(g.size for g in failed)} failed cases)"
            if failed
            else ""
        )
    )
    return 0


def _ceiling(res, cache: dict) -> dict | None:
    """The success ceiling of ``res``'s worlds (:mod:`jaxnav.eval.feasibility`), once per
    suite and robot; None where it does not apply (no pedestrians, or ones that react)."""
    import numpy as np

    from jaxnav.eval.feasibility import NON_REACTIVE, success_ceiling, turn_limit

    sc, t = res.env.scenario, res.traj
    if sc.max_pedestrians == 0 or sc.pedestrian_motion not in NON_REACTIVE:
        return None
    max_w = turn_limit(res.env)
    key = (res.suite, t.radius.tobytes(), t.max_v.tobytes(), max_w, t.ped_pos.shape, t.dt)
    if key not in cache:
        start = time.perf_counter()
        c = success_ceiling(t, max_w=max_w)
        cache[key] = {
            "success": c.rate,
            "kinematics": "holonomic" if max_w is None else f"forward-only, max_w {max_w:g} rad/s",
            "trapped": float(np.mean(c.trapped >= 0)),
            "too_far": float(np.mean(c.too_far)),
            "seconds": round(time.perf_counter() - start, 1),
        }
    return cache[key]


def _family(job) -> dict:
    return {"family": getattr(job, "family", "replay")}


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-." else "-" for c in name).strip("-")


def _embedding(traj, path: Path, opts: dict) -> Path:
    """Observations recorded every OBS_EVERY steps, coloured by episode outcome and time to
    impact (s) of the agent that saw them."""
    import numpy as np

    from jaxnav.eval import pictures

    obs = traj.obs  # (E, T', N, D), every OBS_EVERY steps
    e_, t_, n_, d = obs.shape
    t_s = np.arange(t_) * OBS_EVERY * traj.dt
    alive = t_s[None, :, None] < (traj.steps[:, None, :] * traj.dt)  # seen while active
    outcome = np.where(
        traj.success, "success", np.where(traj.collision_kind > 0, "collision", "timeout")
    )
    hit_t = np.where(traj.collision_kind > 0, traj.steps * traj.dt, np.nan)  # (E, N)
    tti = hit_t[:, None, :] - t_s[None, :, None]
    labels = np.broadcast_to(outcome[:, None, :], alive.shape)
    return pictures.plot_embedding(
        obs[alive], labels[alive], tti[alive], path, method=opts["embedding"]
    )
