"""Evaluation: frozen suites, batched rollouts, trajectory metrics, baselines side by side,
robustness sweeps, failure banks and pictures (``python -m jaxnav.eval``)."""
