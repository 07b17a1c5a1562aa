"""``record-sim``: one simulated episode written as a bag that RViz and ``rosbag play``
open: ``/scan`` (LaserScan, frame ``base_link``), ``/odom`` (Odometry ``odom`` ->
``base_link``), ``/cmd_vel`` (Twist), ``/tf`` (``odom`` -> ``base_link``) and the goal
on ``/move_base_simple/goal`` (PoseStamped in ``odom``), so ``python -m jaxnav.bag
replay`` runs on it too.

Step k is stamped ``start + k * dt``: its scan and pose are the state at that time, its
odometry twist the command being executed then (the previous step's), its ``/cmd_vel``
the command the policy chose from that state.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxnav.bag.writer import BagWriter
from jaxnav.deploy.runner import twist_from_command

START = 1.0  # s, the first stamp (ROS 1 time 0 means "unset")


@dataclasses.dataclass
class Episode:
    """One agent's simulated run: t (K,) s; pos (K, 2) m; theta (K,) rad; vel (K, 2)
    executed command at each time; cmd (K, 2) command chosen at each time (the last one
    repeats the previous; the episode ended); scans (K, B) m; goal (2,) m; beam layout
    angle_min, angle_increment (rad); range_min, range_max (m); kind "diff" or
    "holonomic"; outcome "goal", "collision" or "timeout"."""

    t: np.ndarray
    pos: np.ndarray
    theta: np.ndarray
    vel: np.ndarray
    cmd: np.ndarray
    scans: np.ndarray
    goal: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    kind: str
    outcome: str


def simulate(policy: str, seed: int = 0, steps: int = 0, agent: int = 0) -> Episode:
    """Run the policy file ``policy`` (its own env config) for one episode from
    ``jax.random.PRNGKey(seed)``, at most ``steps`` steps (0: the env's ``max_steps``),
    recording agent ``agent``."""
    import jax

    import jaxnav
    from jaxnav.config import ConfigError
    from jaxnav.eval.controller import load_controller
    from jaxnav.sim.raycast import beam_offsets

    loaded = load_controller(policy=policy)
    env, params = jaxnav.make_env(loaded.env, wrap=False)
    if not 0 <= agent < env.num_agents:
        raise ConfigError("--agent", f"must be in [0, {env.num_agents}), got {agent}")
    act = loaded.controller(env)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    decide = jax.jit(act)
    key = jax.random.PRNGKey(seed)
    k_reset, key = jax.random.split(key)
    obs, state = reset(k_reset, params)
    steps = steps or int(loaded.env.max_steps)
    rec = {"pos": [], "theta": [], "vel": [], "cmd": [], "scans": []}

    def take(s):
        a = s.agents
        rec["pos"].append(np.asarray(a.pos[agent]))
        rec["theta"].append(float(a.theta[agent]))
        rec["vel"].append(np.asarray(a.vel[agent]))
        rec["scans"].append(np.asarray(s.scans[agent, -1]))

    take(state)
    outcome = "timeout"
    for _ in range(steps):
        k_act, k_step, key = jax.random.split(key, 3)
        obs, state, *_ = step(k_step, state, decide(k_act, obs, state, params), params)
        rec["cmd"].append(np.asarray(state.agents.vel[agent]))
        take(state)
        if bool(state.agents.done[agent]):
            outcome = "goal" if bool(state.agents.success[agent]) else "collision"
            break
    rec["cmd"].append(rec["cmd"][-1])
    b = int(loaded.env.lidar.num_beams)
    offsets = np.asarray(beam_offsets(b, params.lidar.fov), float)
    dt = float(params.dt)
    k = len(rec["pos"])
    return Episode(
        t=START + dt * np.arange(k),
        pos=np.asarray(rec["pos"], float),
        theta=np.asarray(rec["theta"], float),
        vel=np.asarray(rec["vel"], float),
        cmd=np.asarray(rec["cmd"], float),
        scans=np.asarray(rec["scans"], float),
        goal=np.asarray(state.agents.goal[agent], float),
        angle_min=float(offsets[0]),
        angle_increment=float(offsets[1] - offsets[0]) if b > 1 else 0.0,
        range_min=float(params.lidar.min_range),
        range_max=float(params.lidar.max_range),
        kind=env.kind,
        outcome=outcome,
    )


def write_episode(ep: Episode, path: str | Path) -> Path:
    """Write ``ep`` as a bag (ROS 1 for ``*.bag``, else a ROS 2 folder)."""
    path = Path(path)
    dt = float(ep.t[1] - ep.t[0]) if len(ep.t) > 1 else 0.0
    with BagWriter(path) as w:
        w.write_pose("/move_base_simple/goal", float(ep.t[0]), "odom", *ep.goal)
        for k, t in enumerate(ep.t):
            t = float(t)
            (x, y), yaw = ep.pos[k], float(ep.theta[k])
            w.write_tf("/tf", t, "odom", "base_link", x, y, yaw)
            vx, vy, om = twist_from_command(ep.kind, *ep.vel[k])
            w.write_odometry("/odom", t, "odom", "base_link", x, y, yaw, vx, vy, om)
            # REP 117: no return within range is +inf, a return closer than range_min -inf
            r = np.where(ep.scans[k] >= ep.range_max, np.inf, ep.scans[k])
            r = np.where(r < ep.range_min, -np.inf, r)
            w.write_scan(
                "/scan",
                t,
                "base_link",
                r,
                ep.angle_min,
                ep.angle_increment,
                ep.range_min,
                ep.range_max,
                scan_time=dt,
            )
            w.write_twist("/cmd_vel", t, *twist_from_command(ep.kind, *ep.cmd[k]))
    return path
