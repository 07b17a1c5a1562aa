"""How far a holonomic Gaussian policy's mean leaves the action box, and how much the
box clip turns its command (README "Actions", ``ppo.action_bound``).

    python benchmarks/action_saturation.py --policy multirobot-anyn --suites crossing-4,circle-10

Plays each suite (perfect sensors, deterministic policy, ``--episodes`` episodes) and
reads the policy's unclipped head output (``Policy.head_output``) at every step of every
robot still driving. Prints, per suite: the fraction of robot-steps with the mean outside
[-1, 1] in either / both components, the median |mean|, and the angle (degrees) between
the mean's direction and the per-component clip's (what the ``gaussian`` head commands;
a ``gaussian_disc`` policy commands the mean's own direction).
"""

from __future__ import annotations

import numpy as np
from policy_probe import observed_suites, probe_args


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(B,) degrees between the directions of (B, 2) vectors."""
    d = np.abs(np.arctan2(a[:, 1], a[:, 0]) - np.arctan2(b[:, 1], b[:, 0]))
    return np.degrees(np.minimum(d, 2 * np.pi - d))


def main() -> None:
    policy, results = observed_suites(probe_args(__doc__, "crossing-4,circle-10", 50))
    head = policy.meta["network"]["policy"]  # gaussian clips; gaussian_disc keeps direction
    for res in results:
        name = res.suite
        mean = policy.head_output(res.traj.obs[res.traj.active])
        out = np.abs(mean) > 1.0
        turn = _angle(mean, np.clip(mean, -1.0, 1.0))
        print(
            f"{name}: {len(mean)} robot-steps, mean outside [-1, 1] in either component "
            f"{out.any(-1).mean():.2f}, in both {out.all(-1).mean():.2f}, median |mean| "
            f"{np.median(np.linalg.norm(mean, axis=-1)):.2f}; a per-component clip turns "
            f"the command by a median {np.median(turn):.1f} deg, 90th percentile "
            f"{np.quantile(turn, 0.9):.1f} deg (this policy's head: {head})"
        )


if __name__ == "__main__":
    main()
