"""``python -m jaxnav.bag {metrics,failures,replay,record-sim} ...`` (see the package
docstring). Bad input prints one line and exits with code 2."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from jaxnav.config import ConfigError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse prints usage too)
        raise ConfigError(self.prog, f"{message} (see --help)")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="python -m jaxnav.bag", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def bag_cmd(name: str, help: str) -> argparse.ArgumentParser:
        c = sub.add_parser(name, help=help, description=help)
        c.add_argument("bag", help="a ROS 1 .bag file or a ROS 2 bag folder")
        c.add_argument("--odom", default="/odom", help="nav_msgs/Odometry topic (/odom)")
        c.add_argument(
            "--scan", default="/scan", help="sensor_msgs/LaserScan topic (/scan; metrics: '' skips)"
        )
        c.add_argument("--radius", type=float, default=None, help="robot radius, m (0.105)")
        c.add_argument("--out", default="", help="write the result here (JSON, .npz)")
        return c

    m = bag_cmd("metrics", "the evaluation's trajectory metrics of a robot's bag")
    m.add_argument("--map", default=None, help="a ROS map.yaml: also path length against A*")
    f = bag_cmd("failures", "near misses and collisions as fragile states (failures.npz)")
    f.add_argument("--goal", default="/move_base_simple/goal", help="PoseStamped goal topic")
    f.add_argument("--config", default=None, help="the training config whose padded sizes to fit")
    f.add_argument("--window", type=float, default=1.0, help="s before each event kept (1.0)")
    r = bag_cmd("replay", "a policy open-loop on the bag, against the recorded commands")
    r.add_argument("--policy", required=True, help="a policy.npz path or a shipped policy name")
    r.add_argument("--cmd", default="/cmd_vel", help="recorded Twist topic (/cmd_vel)")
    r.add_argument("--goal", default="/move_base_simple/goal", help="PoseStamped goal topic")
    r.add_argument("--plot", default="", help="PNG of the commands and errors over time")
    r.add_argument("--stop-distance", type=float, default=0.2, help="the shield's, m (0.2)")
    r.add_argument(
        "--no-limit-acceleration",
        action="store_true",
        help="for a bag recorded with the node's limit_acceleration off",
    )
    r.add_argument(
        "--limit-from",
        choices=("odometry", "command"),
        default="odometry",
        help="as the node's limit_from (odometry)",
    )
    s = sub.add_parser("record-sim", help="a simulated episode as a bag (RViz, rosbag play)")
    s.add_argument("out", help="OUT.bag (ROS 1) or OUT (a ROS 2 bag folder)")
    s.add_argument("--policy", required=True, help="a policy.npz path or a shipped policy name")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--steps", type=int, default=0, help="at most this many steps (max_steps)")
    s.add_argument("--agent", type=int, default=0, help="which robot to record")
    return p


def _radius(args) -> float:
    from jaxnav.bag.metrics import DEFAULT_RADIUS

    r = DEFAULT_RADIUS if args.radius is None else args.radius
    if not (math.isfinite(r) and r > 0):
        raise ConfigError("--radius", f"must be a number > 0 m, got {r}")
    return r


def _goals(bag, topic: str):
    return bag.read_poses(topic) if topic in bag.topics() else None


def _policy(spec: str):
    from jaxnav.deploy import PolicyFileError, load_policy, resolve_policy

    try:
        return resolve_policy(spec), load_policy(resolve_policy(spec))
    except PolicyFileError as e:
        raise ConfigError("--policy", str(e)) from None


def _print_table(values: dict, units: dict | None = None) -> None:
    units = units or {}
    for k, v in values.items():
        shown = f"{v:.4g}" if isinstance(v, float) else str(v)
        print(f"{k:24s} {shown:>12s}  {units.get(k, '')}".rstrip())


def _dump(path: str, payload: dict) -> None:
    if path:
        clean = json.loads(json.dumps(payload, default=float).replace("NaN", "null"))
        Path(path).write_text(json.dumps(clean, indent=1))


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.command == "record-sim":
        from jaxnav.bag.record import simulate, write_episode

        path, _ = _policy(args.policy)
        out = Path(args.out)
        if out.exists():
            raise ConfigError("out", f"{out} exists; bags are never overwritten, pick a new name")
        ep = simulate(str(path), args.seed, args.steps, args.agent)
        write_episode(ep, out)
        kind = "ROS 1" if out.suffix == ".bag" else "ROS 2"
        print(f"wrote {out} ({kind}): {len(ep.t)} steps, {ep.outcome}")
        return 0

    from jaxnav.bag.reader import Bag

    with Bag(args.bag) as bag:
        odom = bag.read_odometry(args.odom)
        if args.command == "metrics":
            from jaxnav.bag.metrics import UNITS, bag_metrics

            scans = bag.read_scans(args.scan) if args.scan else None
            values = bag_metrics(odom, scans, _radius(args), args.map)
            _print_table(values, UNITS)
            _dump(args.out, {"bag": str(args.bag), "radius": _radius(args), "metrics": values})
        elif args.command == "failures":
            from jaxnav.bag.failures import fragile_states, write_fragile_states

            env = _env_config(args.config)
            scans = bag.read_scans(args.scan)
            group, events, frames = fragile_states(
                scans,
                odom,
                _goals(bag, args.goal),
                env,
                _radius(args),
                args.window,
                Path(args.bag).name,
            )
            for e in events:
                print(
                    f"{e.kind:9s} t={e.t - scans.t[0]:8.2f} s  nearest {e.nearest:.3f} m  "
                    f"scans {e.first}-{e.last}"
                )
            if group is None:
                print("no near miss or collision: nothing written")
                return 0
            out = args.out or "failures.npz"
            write_fragile_states(out, group)
            print(f"wrote {out}: {len(frames)} fragile states from {len(events)} events")
        else:
            from jaxnav.bag.replay import plot_replay, replay

            path, policy = _policy(args.policy)
            result = replay(
                policy,
                bag.read_scans(args.scan),
                odom,
                _goals(bag, args.goal),
                bag.read_twists(args.cmd),
                stop_distance=args.stop_distance,
                limit_acceleration=not args.no_limit_acceleration,
                limit_from=args.limit_from,
            )
            summary = result.summary()
            _print_table(summary)
            if args.plot:
                plot_replay(result, args.plot, f"{path.name} on {Path(args.bag).name}")
            _dump(
                args.out,
                {
                    "bag": str(args.bag),
                    "policy": str(path),
                    "summary": summary,
                    "t": result.t.tolist(),
                    "policy_cmd": result.policy.tolist(),
                    "recorded_cmd": result.recorded.tolist(),
                },
            )
    return 0


def _env_config(path: str | None):
    import jaxnav

    return jaxnav.load_config(path, []).env if path else jaxnav.load_config(None, []).env


def run() -> None:
    from jaxnav.cli import run_main

    run_main(main)


if __name__ == "__main__":
    run()
