"""Classical controllers to compare against (and to drive demos)."""

from jaxnav.baselines.dwa import dwa_controller
from jaxnav.baselines.greedy import greedy_action

__all__ = ["dwa_controller", "greedy_action"]
