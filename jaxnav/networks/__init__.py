"""Networks shared by the learners."""

from jaxnav.networks.mlp import (
    CategoricalActor,
    Critic,
    DeterministicActor,
    Encoder,
    GaussianActor,
    QCritic,
    QNetwork,
    TanhGaussianActor,
    encoder_kwargs,
    fold_dueling,
)
from jaxnav.networks.normalizer import RunningStats

__all__ = [
    "CategoricalActor",
    "Critic",
    "DeterministicActor",
    "Encoder",
    "GaussianActor",
    "QCritic",
    "QNetwork",
    "RunningStats",
    "TanhGaussianActor",
    "encoder_kwargs",
    "fold_dueling",
]
