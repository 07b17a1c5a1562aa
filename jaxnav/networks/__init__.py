"""Networks shared by the learners."""

from jaxnav.networks.mlp import (
    CategoricalActor,
    Critic,
    Encoder,
    GaussianActor,
    QCritic,
    TanhGaussianActor,
    encoder_kwargs,
)
from jaxnav.networks.normalizer import RunningStats

__all__ = [
    "CategoricalActor",
    "Critic",
    "Encoder",
    "GaussianActor",
    "QCritic",
    "RunningStats",
    "TanhGaussianActor",
    "encoder_kwargs",
]
