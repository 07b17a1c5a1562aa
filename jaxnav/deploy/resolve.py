"""Which policy file a node or a tool was asked for: a path, or a shipped policy's name.

One function, so that shipped policies (``jaxnav/policies/NAME/policy.npz``, see
:mod:`jaxnav.policies`) and any later source of policies are added in one place.
"""

from __future__ import annotations

from pathlib import Path

from jaxnav import policies
from jaxnav.deploy.policy import PolicyFileError


def shipped_policies() -> list[str]:
    """Names of the policies shipped with jaxnav (``turtlebot3-generalist``, ...)."""
    return policies.names()


def resolve_policy(spec: str) -> Path:
    """The ``policy.npz`` that ``spec`` names: an existing file path, else a shipped name.

    Raises:
        PolicyFileError: one line naming ``spec``, the shipped names and the fix.
    """
    path = Path(spec).expanduser()
    if path.is_file():
        return path
    if path.is_dir() and (path / "policy.npz").is_file():  # a run's export folder
        return path / "policy.npz"
    if spec in shipped_policies():
        return policies.policy_path(spec)
    known = ", ".join(shipped_policies()) or "none yet"
    raise PolicyFileError(
        f"policy {spec!r}: no such file and not a shipped policy name (shipped: {known}); "
        "pass the path of an exported policy.npz (python -m jaxnav.train writes one)"
    )
