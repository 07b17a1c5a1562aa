"""Run exported policies with NumPy alone (this package never imports jax)."""

from jaxnav.deploy.policy import Policy, PolicyFileError, load_policy

__all__ = ["Policy", "PolicyFileError", "load_policy"]
