"""Classical controllers to compare against (and to drive demos)."""

from jaxnav.baselines.dwa import dwa_controller
from jaxnav.baselines.greedy import greedy_action
from jaxnav.baselines.orca import orca_controller

__all__ = ["dwa_controller", "greedy_action", "orca_controller"]
