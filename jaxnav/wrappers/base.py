"""Wrapper base: forwards everything it does not override to the inner env."""

from __future__ import annotations

from typing import Any


class Wrapper:
    """Wraps an env with the gymnax-style ``reset``/``step``. Each wrapper that keeps
    state of its own wraps the inner state in its own state dataclass (``.inner``)."""

    def __init__(self, env: Any):
        self._env = env

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)

    @property
    def unwrapped(self) -> Any:
        env = self._env
        while isinstance(env, Wrapper):
            env = env._env
        return env


def innermost_state(state: Any) -> Any:
    """The bare simulator's EnvState inside any stack of wrapper states."""
    while hasattr(state, "inner"):
        state = state.inner
    return state


def replace_innermost(state: Any, inner: Any) -> Any:
    """``state`` with its bare EnvState replaced by ``inner`` (wrapper states kept)."""
    if hasattr(state, "inner"):
        return state.replace(inner=replace_innermost(state.inner, inner))
    return inner
