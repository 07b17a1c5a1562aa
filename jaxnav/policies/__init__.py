"""Pretrained policies shipped with jaxnav: one folder per policy, named by its name.

Each ``jaxnav/policies/NAME/`` holds ``policy.npz`` + ``policy.json`` (an export, as
``python -m jaxnav.train`` writes one), ``MODEL_CARD.md`` (how it was trained, the suite
and robustness tables, known failure modes), ``card.json`` (the same figures for
machines: the sha256 of every file, and the short check ``tests/test_policies.py``
runs) and pictures. Names resolve wherever a policy path is taken
(:func:`jaxnav.deploy.resolve_policy`). NumPy-free and jax-free: the deploy side uses it.
"""

from __future__ import annotations

import json
from pathlib import Path

POLICIES_DIR = Path(__file__).resolve().parent


def names() -> list[str]:
    """The shipped policies' names (folders holding a ``policy.npz``)."""
    return sorted(p.parent.name for p in POLICIES_DIR.glob("*/policy.npz"))


def policy_path(name: str) -> Path:
    """``jaxnav/policies/NAME/policy.npz`` (KeyError naming the shipped ones if unknown)."""
    if name not in names():
        raise KeyError(f"no shipped policy {name!r} (shipped: {', '.join(names()) or 'none'})")
    return POLICIES_DIR / name / "policy.npz"


def card(name: str) -> dict:
    """The policy's ``card.json``: training, sha256 of its files, evaluation figures."""
    return json.loads((policy_path(name).parent / "card.json").read_text())
