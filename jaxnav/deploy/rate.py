"""Is a control loop running at the rate the policy was trained at? (NumPy-free.)"""

from __future__ import annotations

from collections import deque


class RateMonitor:
    """Watches tick times (s, any clock: ROS time honours ``use_sim_time``) and says when
    the measured rate is off the expected one by more than ``tolerance``.

    The rate is measured over the last ``window`` ticks, so one late tick does not warn
    but a loop that is steadily slow (an overloaded CPU, a wrong timer) does.
    """

    def __init__(self, expected_hz: float, tolerance: float = 0.1, window: int = 20):
        self.expected_hz = float(expected_hz)
        self.tolerance = float(tolerance)
        self.times: deque[float] = deque(maxlen=window)

    def tick(self, t: float) -> str | None:
        """Record a tick at time ``t`` (s); a one-line warning when the rate is off, else
        None (also while fewer than ``window`` ticks have been seen)."""
        if self.times and t < self.times[-1]:  # the clock jumped back (a bag restarted)
            self.times.clear()
        self.times.append(float(t))
        if len(self.times) < (self.times.maxlen or 2):
            return None
        span = self.times[-1] - self.times[0]
        rate = (len(self.times) - 1) / span if span > 0 else float("inf")
        if abs(rate / self.expected_hz - 1.0) > self.tolerance:
            return (
                f"control rate {rate:.1f} Hz differs from the policy's {self.expected_hz:.1f} Hz "
                f"by more than {100 * self.tolerance:.0f}%"
            )
        return None
