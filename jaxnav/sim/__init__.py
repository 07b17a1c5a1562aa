"""The pure-functional simulator (see the README's "Simulator" section)."""

from jaxnav.sim.env import NavEnv
from jaxnav.sim.raycast import beam_offsets, cast_rays
from jaxnav.sim.types import Agents, EnvParams, EnvState, Pedestrians, World

__all__ = [
    "Agents", "EnvParams", "EnvState", "NavEnv", "Pedestrians", "World", "beam_offsets",
    "cast_rays",
]
