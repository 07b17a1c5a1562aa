"""Is the robot getting anywhere? nav2's progress check, for the node and for evaluation.

A robot makes progress while it leaves, within ``timeout`` s, the disc of ``radius`` m
around where it stood when the current window began; each time it leaves, the window
starts again at its new position. nav2's ``SimpleProgressChecker`` (defaults 0.5 m in
10 s) fails a goal the same way. For a learned policy it catches a robot settled short
of its goal, at a point where the policy's mean command is zero (benchmarks/RESULTS.md
rounds 9-10). Robots that dither over more than ``radius`` pass.

NumPy only; works on one robot (positions (2,)) or a batch ((..., 2)), so
:func:`jaxnav.eval.metrics.no_progress` runs this very check over recorded episodes.
"""

from __future__ import annotations

import numpy as np

PROGRESS_RADIUS = 0.5  # m, nav2's required_movement_radius default
PROGRESS_TIMEOUT = 10.0  # s, nav2's movement_time_allowance default


class ProgressChecker:
    """Watches positions over time and says when a robot has not left a ``radius`` m disc
    for longer than ``timeout`` s. Call :meth:`reset` when a new goal comes."""

    def __init__(self, radius: float = PROGRESS_RADIUS, timeout: float = PROGRESS_TIMEOUT):
        if not radius > 0:
            raise ValueError(f"radius: must be > 0 m, got {radius}")
        if not timeout > 0:
            raise ValueError(f"timeout: must be > 0 s, got {timeout}")
        self.radius = float(radius)
        self.timeout = float(timeout)
        self.reset()

    def reset(self) -> None:
        """Forget the window: the next :meth:`check` starts one where the robot is."""
        self._anchor: np.ndarray | None = None  # (..., 2) where each window began (m)
        self._since: np.ndarray | None = None  # (...,) when it began (s)
        self._last_t: float | None = None

    def check(self, t: float, xy, running=True) -> np.ndarray:
        """Record the position(s) ``xy`` (..., 2) m at time ``t`` (s, any clock).

        Args:
            running: (...,) bool, or one bool: robots still driving to their goal. A
                robot that is not running (arrived, stopped on purpose) starts a fresh
                window at its next running check.

        Returns:
            (...,) bool (a NumPy bool for one robot): True where the robot has stayed
            within ``radius`` of its window's start for more than ``timeout`` s.
        """
        xy = np.asarray(xy, float)
        running = np.broadcast_to(np.asarray(running, bool), xy.shape[:-1])
        t = float(t)
        if self._anchor is None or self._last_t is None or t < self._last_t:
            # the first check, or the clock jumped back (a bag restarted): a new window
            self._anchor, self._since = xy.copy(), np.full(xy.shape[:-1], t)
        self._last_t = t
        moved = np.linalg.norm(xy - self._anchor, axis=-1) > self.radius
        restart = moved | ~running
        self._anchor = np.where(restart[..., None], xy, self._anchor)
        self._since = np.where(restart, t, self._since)
        return running & (t - self._since > self.timeout)

    def message(self, distance_to_goal: float) -> str:
        """The one-line warning for a robot that is not making progress."""
        return (
            f"no progress: moved less than {self.radius:g} m in {self.timeout:g} s, "
            f"{distance_to_goal:.2f} m from the goal (settled short of it or held back: "
            "send a new goal, or drive it clear)"
        )
