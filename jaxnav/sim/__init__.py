"""The pure-functional simulator (see the README's "Simulator" section)."""

from jaxnav.sim.raycast import beam_offsets, cast_rays, cast_rays_along
from jaxnav.sim.types import Agents, EnvParams, EnvState, Pedestrians, World


def __getattr__(name: str):
    # NavEnv composes the scenarios, which themselves build on jaxnav.sim.types: import
    # it on first use so that importing the types never pulls in the scenarios.
    if name == "NavEnv":
        from jaxnav.sim.env import NavEnv

        return NavEnv
    raise AttributeError(f"module 'jaxnav.sim' has no attribute {name!r}")


__all__ = [
    "Agents",
    "EnvParams",
    "EnvState",
    "NavEnv",
    "Pedestrians",
    "World",
    "beam_offsets",
    "cast_rays",
    "cast_rays_along",
]
