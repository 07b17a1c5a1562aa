"""Classical controllers to compare against (and to drive demos)."""

from jaxnav.baselines.greedy import greedy_action

__all__ = ["greedy_action"]
