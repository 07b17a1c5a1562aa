"""What a multi-robot policy's timed-out robots see, and what would set them moving
(benchmarks/RESULTS.md, "Pretrained policies", round 9).

    python benchmarks/stall_probe.py --policy multirobot-anyn --suites crossing-1,crossing-2

Plays each suite (perfect sensors, deterministic policy, ``--episodes`` episodes) and
takes the observation of every robot that timed out at its last step. Prints, per suite:
how many of them stand still (command under 5% of top speed), and the progress
component of the command (along the goal bearing, in units of the robot's top speed)
for the observation as it is and edited:

* ``open lidar``: every beam at max range;
* ``no neighbours``: every neighbour slot emptied (the padding, validity 0);
* ``neighbour behind``: the first slot holds a standing robot of radius 0.4 m 5 m behind,
  opposite the goal (the others emptied).

A robot that stands still in front of its goal with the observation as it is sits at a
fixed point of the policy: the mean command is zero there, so the deterministic policy
never leaves it.
"""

from __future__ import annotations

import numpy as np
from policy_probe import observed_suites, probe_args

from jaxnav.sim.observation import NEIGHBOR_FEATURES


def _variants(obs: np.ndarray, slices: dict) -> dict[str, np.ndarray]:
    """The (B, D) last observations as they are and edited (see the module docstring)."""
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
    return {"as is": obs, "open lidar": opened, "no neighbours": empty, "neighbour behind": behind}


def main() -> None:
    args = probe_args(__doc__, "crossing-1,crossing-2", 100)
    policy, results = observed_suites(args)
    slices = policy.meta["observation"]["slices"]
    g0 = slices["goal"][0]
    top = float(policy.meta["robot"]["max_v"][1])  # Policy.command scales the action by it

    def unit(obs: np.ndarray) -> np.ndarray:  # (B, 2) holonomic command / top speed
        return policy.command(obs) / top

    for res in results:
        name, t = res.suite, res.traj
        e, n = np.nonzero(~t.success & (t.collision_kind == 0))
        if len(e) == 0:
            print(f"{name}: no timeouts in {args.episodes} episodes")
            continue
        last = t.obs[e, t.steps[e, n] - 1, n]  # (B, D) at the robot's last step
        bearing = last[:, g0 + 1 : g0 + 3]
        cells = []
        for label, obs in _variants(last, slices).items():
            progress = (unit(obs) * bearing).sum(-1)
            cells.append(
                f"{label} {np.median(progress):+.2f} ({np.mean(progress > 0.5):.0%} > 0.5)"
            )
        still = np.linalg.norm(unit(last), axis=-1) < 0.05
        print(
            f"{name}: {len(e)} timeouts, {still.mean():.0%} standing still at their last "
            f"step; median progress component of the command (top speed = 1): " + ", ".join(cells)
        )


if __name__ == "__main__":
    main()
