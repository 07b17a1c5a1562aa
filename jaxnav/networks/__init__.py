"""Networks shared by the learners."""

from jaxnav.networks.mlp import CategoricalActor, Critic, Encoder, GaussianActor, encoder_kwargs
from jaxnav.networks.normalizer import RunningStats

__all__ = ["CategoricalActor", "Critic", "Encoder", "GaussianActor", "RunningStats",
           "encoder_kwargs"]
