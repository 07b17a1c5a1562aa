"""Wrapper base: forwards everything it does not override to the inner env."""

from __future__ import annotations

import zlib
from typing import Any

import jax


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


def own_key(key: jax.Array, tag: str) -> jax.Array:
    """A wrapper's own reset key, apart from the ``key`` it passes on unchanged.

    Why: the inner env gets the very key the wrapper got, so the world, agents and
    pedestrians a key resets to do not depend on which wrappers are configured — an
    evaluation suite shows every controller and every sensor perturbation the same
    worlds. ``tag`` names the wrapper (a large positive fold-in value, far from the small counters
    ``jax.random.split`` derives from the same key).
    """
    return jax.random.fold_in(key, (zlib.crc32(tag.encode()) & 0x3FFFFFFF) | 0x10000000)
