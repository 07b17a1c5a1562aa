"""Open-loop replay: a policy run on a bag's scans and odometry, its commands set against
the recorded ``/cmd_vel``.

Each scan is one control tick of :class:`jaxnav.deploy.PolicyRunner` (the ROS nodes'
step: observation, policy, acceleration limits, shield), with the last odometry message
and the last goal at or before the scan. The recorded command a tick is compared with
is the first one recorded at or after the scan (the command the robot sent in answer to
it) within ``max_lag`` s. Open loop: the bag's motion came from whatever drove the robot
then, so a policy that differs early sees states it would not have reached; the error
is a per-step difference, not a prediction of a closed-loop run.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxnav.bag.reader import Odometry, Poses, Scans, Twists, latest_before
from jaxnav.deploy.policy import Policy
from jaxnav.deploy.runner import PolicyRunner, velocity_from_twist


@dataclasses.dataclass
class Replay:
    """Per tick (the scans that had odometry and a goal): t (P,) s; policy (P, 2) and
    recorded (P, 2) commands (v m/s, omega rad/s; body vx, vy for holonomic robots),
    recorded NaN where no command followed within ``max_lag``; scan (P,) indices."""

    t: np.ndarray
    policy: np.ndarray
    recorded: np.ndarray
    scan: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """(P, 2) policy - recorded."""
        return self.policy - self.recorded

    def summary(self) -> dict[str, float]:
        """Mean |error|, RMS and max |error| of each component over the compared ticks."""
        ok = np.isfinite(self.recorded).all(axis=1)
        e = self.error[ok]
        out: dict[str, float] = {"ticks": float(len(self.t)), "compared": float(ok.sum())}
        for k, name in enumerate(("v", "w")):
            col = e[:, k]
            out[f"{name}_mean_abs"] = float(np.abs(col).mean()) if col.size else float("nan")
            out[f"{name}_rms"] = float(np.sqrt((col**2).mean())) if col.size else float("nan")
            out[f"{name}_max_abs"] = float(np.abs(col).max()) if col.size else float("nan")
        return out


def replay(
    policy: Policy,
    scans: Scans,
    odom: Odometry,
    goals: Poses | None,
    cmds: Twists,
    stop_distance: float = 0.2,
    goal_tolerance: float = 0.2,
    max_lag: float = 0.5,
    limit_acceleration: bool = True,
    limit_from: str = "odometry",
) -> Replay:
    """Run ``policy`` open-loop on the bag (see the module docstring). Without ``goals``
    the goal is the last odometry position. The runner is reset whenever a new goal
    message applies, as the node resets on each goal. ``limit_acceleration`` and
    ``limit_from`` as the node's parameters of those names."""
    runner = PolicyRunner(policy, stop_distance, goal_tolerance, limit_acceleration, limit_from)
    # the recorded cmd_vel twists as command pairs, by the runner's own conversion
    rec_all = np.array(
        [
            velocity_from_twist(runner.kinematics, lx, ly, az)
            for (lx, ly), az in zip(cmds.linear, cmds.angular)
        ],
        float,
    ).reshape(-1, 2)
    ts, got, want, idx = [], [], [], []
    current_goal = None
    for i, t in enumerate(scans.t):
        k = int(latest_before(odom.t, t))
        g = -1 if goals is None else int(latest_before(goals.t, t))
        if k < 0 or (goals is not None and g < 0):
            continue
        if g != current_goal:
            runner.reset()
            current_goal = g
        goal = odom.pos[-1] if goals is None else goals.xy[g]
        velocity = velocity_from_twist(runner.kinematics, *odom.twist[k])
        pose = (odom.pos[k, 0], odom.pos[k, 1], odom.yaw[k])
        cmd = runner.step(runner.scan(*scans.fields(i)), pose, velocity, goal)
        j = int(np.searchsorted(cmds.t, t, side="left"))
        ok = j < len(cmds.t) and cmds.t[j] - t <= max_lag
        ts.append(t), got.append((cmd.v, cmd.w)), idx.append(i)
        want.append(rec_all[j] if ok else (np.nan, np.nan))
    f = lambda x: np.asarray(x, float).reshape(-1, 2)
    return Replay(np.asarray(ts, float), f(got), f(want), np.asarray(idx, int))


def plot_replay(result: Replay, path: str | Path, title: str = "") -> Path:
    """Commands and their difference over time (two panels per component) as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.t - (result.t[0] if len(result.t) else 0.0)
    fig, axes = plt.subplots(2, 2, figsize=(10, 5), sharex=True)
    for k, (name, unit) in enumerate((("v", "m/s"), ("omega", "rad/s"))):
        axes[0, k].plot(t, result.recorded[:, k], label="recorded /cmd_vel")
        axes[0, k].plot(t, result.policy[:, k], label="policy (open loop)")
        axes[0, k].set_ylabel(f"{name} ({unit})")
        axes[1, k].plot(t, result.error[:, k], color="tab:red")
        axes[1, k].axhline(0.0, color="0.6", lw=0.8)
        axes[1, k].set_ylabel(f"policy - recorded ({unit})")
        axes[1, k].set_xlabel("time since the first scan (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title or "open-loop replay")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
