"""DDPG: :class:`~jaxnav.algorithms.td3.train.TD3` reading the ``ddpg`` section, whose
defaults switch TD3's additions off (one critic, no target smoothing, no delay) and
make the Gaussian exploration noise decay per world step (``ddpg.noise_scale``,
``ddpg.noise_decay``); ``ddpg.noise=ou`` gives Ornstein-Uhlenbeck noise."""

from __future__ import annotations

from jaxnav.algorithms.td3.train import TD3


class DDPG(TD3):
    section = "ddpg"
