"""What a multi-robot policy's timed-out robots see, and what would set them moving
(benchmarks/RESULTS.md, "Pretrained policies", rounds 9 and 10).

    python benchmarks/stall_probe.py --policy multirobot-anyn --suites crossing-1,crossing-2

Plays each suite (perfect sensors, deterministic policy, ``--episodes`` episodes) and
takes the observation of every robot that timed out at its last step. Prints, per suite:
how many of them stand still (command under 5% of top speed), and the progress
component of the command (along the goal bearing, in units of the robot's top speed)
for the observation as it is and edited:

* ``open lidar``: every beam at max range;
* ``no neighbours``: every neighbour slot emptied (the padding, validity 0);
* ``neighbour behind``: the first slot holds a standing robot of radius 0.4 m 5 m behind,
  opposite the goal (the others emptied);
* ``open toward goal``: the beams within 45° of the goal bearing at max range (every
  frame), the rest of the scan kept;
* ``goal turned 90°`` / ``goal turned 180°``: the goal's bearing turned by that much, its
  distance kept (the progress is then measured toward the turned goal).

It also prints how often the nearest lidar return lies within 45° of the goal bearing.

A robot that stands still in front of its goal with the observation as it is sits at a
fixed point of the policy: the mean command is zero there, so the deterministic policy
never leaves it.
"""

from __future__ import annotations

import numpy as np
from policy_probe import observed_suites, probe_args

from jaxnav.deploy import ObservationBuilder
from jaxnav.sim.observation import NEIGHBOR_FEATURES


def _apart(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| of two angles (rad, broadcast), wrapped to [0, pi]."""
    return np.abs(np.angle(np.exp(1j * (a - b))))


def _variants(obs: np.ndarray, slices: dict, beams: np.ndarray) -> dict[str, np.ndarray]:
    """The (B, D) last observations as they are and edited (see the module docstring);
    ``beams`` (K,) the beam angles (rad, robot frame)."""
    lidar, nb = slice(*slices["lidar"]), slice(*slices["neighbors"])
    g0 = slices["goal"][0]  # distance, cos(bearing), sin(bearing)
    opened = obs.copy()
    opened[:, lidar] = 1.0  # encoded as range / max_range
    empty = obs.copy()
    empty[:, nb] = 0.0
    behind = empty.copy()
    slot = np.zeros((len(obs), NEIGHBOR_FEATURES), obs.dtype)
    slot[:, 0:2] = -5.0 * obs[:, g0 + 1 : g0 + 3]  # x, y in the robot frame
    slot[:, 4:6] = (0.4, 1.0)  # radius, valid
    behind[:, nb.start : nb.start + NEIGHBOR_FEATURES] = slot
    out = {"as is": obs, "open lidar": opened, "no neighbours": empty, "neighbour behind": behind}
    bearing = np.arctan2(obs[:, g0 + 2], obs[:, g0 + 1])
    cone = _apart(beams[None], bearing[:, None]) < np.pi / 4
    frames = (lidar.stop - lidar.start) // len(beams)
    toward = obs.copy()
    toward[:, lidar] = np.where(np.tile(cone, (1, frames)), 1.0, obs[:, lidar])
    out["open toward goal"] = toward
    for deg in (90, 180):
        turned = obs.copy()
        turned[:, g0 + 1] = np.cos(bearing + np.deg2rad(deg))
        turned[:, g0 + 2] = np.sin(bearing + np.deg2rad(deg))
        out[f"goal turned {deg}°"] = turned
    return out


def main() -> None:
    args = probe_args(__doc__, "crossing-1,crossing-2", 100)
    policy, results = observed_suites(args)
    slices = policy.meta["observation"]["slices"]
    g0 = slices["goal"][0]
    top = float(policy.meta["robot"]["max_v"][1])  # Policy.command scales the action by it
    beams = ObservationBuilder(policy.meta).beam_angles  # (B,) rad, robot frame

    def unit(obs: np.ndarray) -> np.ndarray:  # (B, 2) holonomic command / top speed
        return policy.command(obs) / top

    for res in results:
        name, t = res.suite, res.traj
        e, n = np.nonzero(~t.success & (t.collision_kind == 0))
        if len(e) == 0:
            print(f"{name}: no timeouts in {args.episodes} episodes")
            continue
        last = t.obs[e, t.steps[e, n] - 1, n]  # (B, D) at the robot's last step
        cells = []
        for label, obs in _variants(last, slices, beams).items():
            progress = (unit(obs) * obs[:, g0 + 1 : g0 + 3]).sum(-1)  # toward its goal
            cells.append(
                f"{label} {np.median(progress):+.2f} ({np.mean(progress > 0.5):.0%} > 0.5)"
            )
        still = np.linalg.norm(unit(last), axis=-1) < 0.05
        scan = last[:, slice(*slices["lidar"])][:, -len(beams) :]  # the newest frame
        bearing = np.arctan2(last[:, g0 + 2], last[:, g0 + 1])
        toward = _apart(beams[np.argmin(scan, axis=-1)], bearing) < np.pi / 4
        print(
            f"{name}: {len(e)} timeouts, {still.mean():.0%} standing still at their last "
            f"step, {toward.mean():.0%} with the nearest return within 45° of the goal "
            "bearing; median progress component of the command (top speed = 1): " + ", ".join(cells)
        )


if __name__ == "__main__":
    main()
