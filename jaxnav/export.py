"""Trained policy -> ``policy.npz`` (flat named weights) + ``policy.json`` (metadata).

    python -m jaxnav.export run_dir=RUN [checkpoint=best|latest|STEP] [out=DIR] [onnx=true]
        [hide_beyond_goal=DEGREES] [velocity_filter=off|on|H:M:W[:r]] [goal_frame=off|DEGREES]
        [open_space=off|on|HORIZON[:MARGIN[:DETOUR[:NEAR[:ROTATE]]]]]
        [route=off|astar[:LOOKAHEAD[:INFLATE[:CLEAR[:ROTATE[:DEVIATION[:PURSUE]]]]]]]

(also run automatically at the end of training). ``velocity_filter=on`` (holonomic
policies) writes the default safety filter of :mod:`jaxnav.deploy.velocity_filter` into
policy.json (``HORIZON:MARGIN:WALL_HORIZON[:r]``, s, m, s, another one;
``python benchmarks/velocity_filter.py`` measures the settings): the deploy runtime, the
ROS nodes and the evaluation then pass the network's actions through it (the ONNX
graph stays the bare network).
``goal_frame=DEGREES`` (holonomic policies with a full-circle lidar) records the goal
frame of :mod:`jaxnav.deploy.goal_frame`: the network then runs on observations turned
so that the goal lies at that bearing (``python benchmarks/goal_frame.py`` measures
which bearing suits a policy; the ONNX graph stays the bare network).
``open_space=on`` (continuous actions; or ``HORIZON[:MARGIN[:DETOUR[:NEAR[:ROTATE]]]]``,
s, m, degrees, m, degrees) records the open-space rule of :mod:`jaxnav.deploy.open_space`:
the robot then drives straight to its goal (a diff drive: turns towards it and follows
the pursuit arc; ``on`` gives it the holonomic defaults, 4 s and 0.3 m: spell out a
diff drive's setting, ``10:0.1:0:0:60`` measured for the TurtleBot3 generalist, RESULTS
round 23) wherever the way there is clear, and runs the network elsewhere (``python
benchmarks/open_space.py`` measures the settings for holonomic policies).
``route=astar[:...]`` records how the policy follows a global plan when it is given one
(:mod:`jaxnav.deploy.route`; ``python benchmarks/route.py --policy ...`` picks the
setting): :class:`jaxnav.deploy.PolicyRunner`, the ROS 1 node and the evaluation's
``route=policy`` then use it.
``hide_beyond_goal`` exports the same weights with ``env.observation.hide_beyond_goal``
set (0 turns it off): the evaluation, the deploy builder and the ROS nodes then hide the
returns beyond the goal for a policy trained without (``multirobot-anyn`` ships so; see
its model card).

The pair is everything :mod:`jaxnav.deploy` needs to run the policy with NumPy alone:

* ``policy.npz`` (``allow_pickle=False``): ``actor/<module path>/<param>`` weight arrays,
  ``obs_mean`` and ``obs_var`` (the observation normalizer; identity when disabled).
* ``policy.json``: ``format_version``, ``algorithm``, ``network`` (hidden sizes,
  activation, encoder, neighbour encoder), ``observation`` (size, named slices, lidar
  beams and angles, range limits, neighbour slot layout, normalization clip),
  ``action`` (type, table, units, bounds, dt), ``robot`` limits, ``jaxnav_version`` and
  ``sha256`` of the weights.

A policy with a set encoder of the neighbours (``network.neighbors`` deepsets or
attention) runs with any number of neighbour slots: its normalizer is the identity over
the neighbour block (0 and 1 in ``obs_mean``/``obs_var``), so a deployment with K' slots
extends it with more of the same (:mod:`jaxnav.deploy.policy` does).
"""

from __future__ import annotations

import dataclasses
import io
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import numpy as np
from flax import traverse_util

import jaxnav
from jaxnav.config import Config, to_dict
from jaxnav.deploy import goal_frame
from jaxnav.deploy.open_space import OpenSpaceSpec, parse_choice, pursuit_unsupported
from jaxnav.deploy.policy import HEAD_RULES, check_metadata, weights_sha256  # the loader's
from jaxnav.deploy.route import RouteSpec
from jaxnav.deploy.route import parse_choice as parse_route
from jaxnav.deploy.velocity_filter import FilterSpec, supports
from jaxnav.deploy.velocity_filter import parse_choice as parse_filter
from jaxnav.networks.neighbors import raw_neighbors
from jaxnav.networks.normalizer import CLIP, RunningStats
from jaxnav.sim.observation import NEIGHBOR_FEATURES
from jaxnav.sim.raycast import beam_offsets

FORMAT_VERSION = 2


def policy_arrays(actor_params: Any, obs_stats: RunningStats, normalize: bool) -> dict:
    flat = traverse_util.flatten_dict(jax.device_get(actor_params)["params"], sep="/")
    arrays = {f"actor/{k}": np.asarray(v, np.float32) for k, v in flat.items()}
    d = int(np.shape(obs_stats.mean)[0])
    arrays["obs_mean"] = (
        np.asarray(obs_stats.mean, np.float32) if normalize else np.zeros(d, np.float32)
    )
    arrays["obs_var"] = (
        np.asarray(obs_stats.var, np.float32) if normalize else np.full(d, 1.0 - 1e-8, np.float32)
    )
    return arrays


def policy_metadata(cfg: Config, env, algorithm: str, policy_kind: str, arrays: dict) -> dict:
    p = env.default_params()
    b = cfg.env.lidar.num_beams
    offsets = np.asarray(beam_offsets(b, p.lidar.fov), np.float64)
    discrete = env.num_actions is not None
    return {
        "format_version": FORMAT_VERSION,
        "algorithm": algorithm,
        "jaxnav_version": jaxnav.__version__,
        # the action head: gaussian: clip(mean); gaussian_disc: mean / max(1, |mean|);
        # tanh_gaussian, deterministic_tanh: tanh(mean); categorical: argmax of the
        # logits (or Q-values); head_rule says it
        "network": {
            **to_dict(cfg.network),
            "policy": policy_kind,
            "head_rule": HEAD_RULES[policy_kind],
        },
        # the whole env config: jaxnav.eval rebuilds the policy's sensors, robot and
        # observation from it (the deploy side reads only the fields below)
        "env": to_dict(cfg.env),
        "observation": {
            "size": env.obs_size,
            "slices": {k: list(v) for k, v in env.layout.slices.items()},
            "num_beams": b,
            "frame_stack": cfg.env.observation.frame_stack,
            "num_neighbors": cfg.env.observation.num_neighbors,
            "lidar_fov": float(p.lidar.fov),
            "lidar_angle_min": float(offsets[0]),
            "lidar_angle_increment": float(offsets[1] - offsets[0]) if b > 1 else 0.0,
            "lidar_min_range": float(p.lidar.min_range),
            "lidar_max_range": float(p.lidar.max_range),
            "lidar_encoding": "clip(range, min_range, max_range) / max_range",
            # degrees: each beam this close to the goal bearing that reads farther than
            # the goal distance + own radius reads 1 (max range); 0 off. Part of
            # building the observation (ObservationBuilder), before the ONNX graph
            "hide_beyond_goal": float(cfg.env.observation.hide_beyond_goal),
            "goal_encoding": "distance_m, cos(bearing), sin(bearing) in the robot frame",
            "neighbor_encoding": f"{NEIGHBOR_FEATURES} per slot, nearest first: x, y (m), "
            "vx, vy (m/s, relative) in the robot frame, radius (m), flag (1 a robot, or "
            "any real disc without neighbor_kind; 2 a pedestrian with it; 0 padding: an "
            "all-zero slot)",
            # a pedestrian's slot flag is 2 (ObservationBuilder.neighbors_from_tracks)
            "neighbor_kind": bool(cfg.env.observation.neighbor_kind),
            "normalization": {"clip": CLIP, "eps": 1e-8},
        },
        "action": {
            "type": "discrete" if discrete else "continuous",
            "kinematics": env.kind,
            "table": np.asarray(env.table).tolist() if discrete else None,
            "semantics": (
                "diff: a0 -> v affinely on [min_v, max_v] m/s, a1 -> omega on "
                "[-max_w, max_w] rad/s; holonomic: body (vx, vy) = a * max_v m/s"
            )
            if not discrete
            else "table rows are fractions of (max_v, max_w) (diff) or "
            "body (vx, vy)/max_v (holonomic)",
            "dt": float(p.dt),
        },
        "robot": {
            "radius": np.asarray(p.robot.radius).tolist(),
            "max_v": np.asarray(p.robot.max_v).tolist(),
            "min_v": float(p.robot.min_v),
            "max_w": float(p.robot.max_w),
            # the dynamics' acceleration limits (m/s^2, rad/s^2): PolicyRunner holds each
            # command to what the simulator would have reached from the measured velocity
            "max_acc_v": float(p.robot.max_acc_v),
            "max_acc_w": float(p.robot.max_acc_w),
        },
        "sha256": weights_sha256(arrays),
    }


def export_policy(
    out: str | Path,
    actor_params: Any,
    obs_stats: RunningStats,
    normalize: bool,
    policy_kind: str,
    cfg: Config,
    env,
    algorithm: str,
    deploy: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``<out>.npz`` and ``<out>.json``; ``normalize``: whether the policy used
    ``obs_stats`` (identity normalizer otherwise); ``deploy``: policy.json's deploy-time
    sections, ``velocity_filter``, ``goal_frame``, ``open_space`` and ``route``
    (:func:`deploy_sections`; None: none). Returns the npz path."""
    out = Path(out)
    if normalize and cfg.network.neighbors != "flat":  # what the learner's normalize did
        obs_stats = raw_neighbors(obs_stats, env.layout.slices["neighbors"])
    arrays = policy_arrays(actor_params, obs_stats, normalize)
    meta = policy_metadata(cfg, env, algorithm, policy_kind, arrays)
    if deploy:
        meta.update(deploy)
        check_metadata(meta)  # a diff-drive or discrete policy cannot take them
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    npz = out.with_suffix(".npz")
    npz.write_bytes(buf.getvalue())
    out.with_suffix(".json").write_text(json.dumps(meta, indent=1))
    return npz


def deploy_sections(
    velocity_filter: FilterSpec | None = None,
    goal_frame_deg: float | None = None,
    rule: OpenSpaceSpec | None = None,
    route: RouteSpec | None = None,
) -> dict[str, Any]:
    """policy.json's deploy-time sections: the velocity filter's settings, the goal
    frame's bearing (degrees), the open-space rule and the route setting, each left out
    when None."""
    out: dict[str, Any] = {}
    if route is not None:
        out["route"] = route.to_dict()
    if rule is not None:
        out["open_space"] = rule.to_dict()
    if velocity_filter is not None:
        out["velocity_filter"] = dataclasses.asdict(velocity_filter)
    if goal_frame_deg is not None:
        out["goal_frame"] = {"bearing_deg": float(goal_frame_deg)}
    return out


def export_seeds(
    out: Path, cfg: Config, env, algo, state: Any, deploy: Mapping[str, Any] | None = None
) -> list[Path]:
    """Export every seed of a (seed-batched) training state: seed ``train.seed`` as
    ``<out>.npz``, the others as ``<out>_seed<N>.npz``."""
    paths = []
    for i in range(cfg.train.num_seeds):
        one = jax.tree_util.tree_map(lambda x, i=i: x[i], state)
        actor, stats = algo.policy_params(one)
        suffix = "" if i == 0 else f"_seed{cfg.train.seed + i}"
        paths.append(
            export_policy(
                out.with_name(out.name + suffix),
                actor,
                stats,
                algo.normalizes_obs,
                algo.policy_kind,
                cfg,
                env,
                cfg.algo,
                deploy,
            )
        )
    return paths


def main(argv: list[str]) -> int:
    from jaxnav.cli import split_args
    from jaxnav.config import ConfigError
    from jaxnav.run_dir import load_run

    opts, rest = split_args(
        argv,
        {
            "run_dir": "",
            "checkpoint": "latest",
            "out": "",
            "onnx": "false",
            "hide_beyond_goal": "",
            "velocity_filter": "off",
            "goal_frame": "off",
            "open_space": "off",
            "route": "off",
        },
    )
    if rest:
        raise ConfigError(
            rest[0].split("=")[0],
            "unknown option (run_dir, checkpoint, out, onnx, hide_beyond_goal, velocity_filter, "
            "goal_frame, open_space, route)",
        )
    if opts["onnx"] not in ("true", "false"):
        raise ConfigError("onnx", f"expected true or false, got {opts['onnx']!r}")
    try:
        spec = parse_filter(opts["velocity_filter"])
    except ValueError as e:
        raise ConfigError("velocity_filter", str(e)) from None
    if not opts["run_dir"]:
        raise ConfigError("run_dir", "give the run directory: run_dir=runs/...")
    hide = None
    if opts["hide_beyond_goal"]:
        try:
            hide = float(opts["hide_beyond_goal"])
        except ValueError:
            raise ConfigError("hide_beyond_goal", "expected degrees, e.g. 45") from None
    cfg, env, algo, state = load_run(opts["run_dir"], opts["checkpoint"])
    bearing = None
    if opts["goal_frame"] != "off":
        try:
            bearing = goal_frame.parse_bearing(opts["goal_frame"])
        except ValueError:
            msg = f"expected off or a bearing in degrees, e.g. 30, got {opts['goal_frame']!r}"
            raise ConfigError("goal_frame", msg) from None
        why = goal_frame.unsupported(env.kind, env.actions, cfg.env.lidar.fov)
        if why:
            raise ConfigError("goal_frame", f"{why}: leave it off")
    try:
        rule = parse_choice(opts["open_space"])
    except ValueError as e:
        raise ConfigError("open_space", str(e)) from None
    if rule is not None and env.kind == "diff":  # a diff drive's rule is the pursuit arc
        why = pursuit_unsupported(env.actions, rule)
        if why:
            raise ConfigError("open_space", f"{why}: leave it off")
    for key, section in (("velocity_filter", spec), ("open_space", rule)):
        diff_rule = key == "open_space" and env.kind == "diff"
        if section is not None and not diff_rule and not supports(env.kind, env.actions):
            raise ConfigError(
                key,
                f"needs a holonomic policy with continuous actions (this run: {env.kind}, "
                f"{env.actions}): leave it off",
            )
    if hide is not None:  # the observation's layout and size are unchanged by it
        o = dataclasses.replace(cfg.env.observation, hide_beyond_goal=hide)
        cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, observation=o))
    try:
        route = parse_route(opts["route"])
    except ValueError as e:
        raise ConfigError("route", str(e)) from None
    if route is not None and cfg.env.observation.hide_beyond_goal > 0:
        raise ConfigError(
            "route",
            "this policy hides the returns beyond its goal, which would hide them beyond the "
            "carrot: leave it off (or export with hide_beyond_goal=0)",
        )
    out = Path(opts["out"] or opts["run_dir"])
    out.mkdir(parents=True, exist_ok=True)
    name = "policy" if opts["checkpoint"] == "latest" else f"policy_{opts['checkpoint']}"
    deploy = deploy_sections(spec, bearing, rule, route)
    for path in export_seeds(out / name, cfg, env, algo, state, deploy):
        print(f"wrote {path} and {path.with_suffix('.json')}")
        if opts["onnx"] == "true":
            from jaxnav.onnx_export import to_onnx

            print(f"wrote {to_onnx(path)}")
    return 0


if __name__ == "__main__":
    from jaxnav.cli import run_main

    run_main(main)
