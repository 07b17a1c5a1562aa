"""The observation's lidar returns beyond the goal hidden (``env.observation.
hide_beyond_goal``; see :func:`jaxnav.sim.observation.hide_beyond_goal`)."""

from __future__ import annotations

import math

from jaxnav.sim.observation import hide_beyond_goal
from jaxnav.sim.raycast import beam_offsets
from jaxnav.wrappers.base import Wrapper


class HideBeyondGoal(Wrapper):
    """Edits every observation the wrappers inside it return, with no state of its own.

    It sits outside the sensor noise and the observation delay: the edit reads the goal
    and the scan the robot has (noisy, late), as the deploy builder does on the robot."""

    def __init__(self, env, degrees: float):
        super().__init__(env)
        self.cone = math.radians(float(degrees))

    def _hide(self, obs, params):
        env = self.unwrapped
        angles = beam_offsets(env.num_beams, params.lidar.fov)
        return hide_beyond_goal(obs, env.layout, angles, self.cone, params.lidar.max_range)

    def reset(self, key, params):
        obs, state = self._env.reset(key, params)
        return self._hide(obs, params), state

    def step(self, key, state, action, params):
        obs, state, r, term, trunc, info = self._env.step(key, state, action, params)
        return self._hide(obs, params), state, r, term, trunc, info
