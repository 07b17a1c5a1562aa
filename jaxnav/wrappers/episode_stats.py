"""Per-episode statistics, reported in ``info["episode"]`` on the step a world ends."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from jaxnav.wrappers.base import Wrapper, innermost_state


@struct.dataclass
class EpisodeStatsState:
    inner: object
    ret: jax.Array  # (N,) running return
    length: jax.Array  # (N,) steps each agent was active


class EpisodeStats(Wrapper):
    """Adds ``info["episode"]``: per-agent ``return``, ``length``, ``success``,
    ``collision`` (bool), ``collision_kind``, ``timeout``, ``present`` (all (N,); an
    absent slot of ``env.agents_range`` is no episode) and ``done`` (()), True on the
    step the whole world finished; with ``env.scenario.mix`` also ``entry`` (E,) bool,
    the one-hot mixture entry of the world. Values are the episode's so far on other
    steps; read them where ``done``."""

    def reset(self, key, params):
        obs, inner = self._env.reset(key, params)
        n = self._env.num_agents
        return obs, EpisodeStatsState(inner, jnp.zeros((n,)), jnp.zeros((n,), jnp.int32))

    def step(self, key, state, action, params):
        obs, inner, reward, term, trunc, info = self._env.step(key, state.inner, action, params)
        active = info["active"]
        ret = state.ret + jnp.where(active, reward, 0.0)
        length = state.length + active.astype(jnp.int32)
        agents = innermost_state(inner).agents
        info = dict(info)
        info["episode"] = {
            "return": ret,
            "length": length,
            "success": agents.success,
            "collision": agents.collision > 0,
            "collision_kind": agents.collision,
            "timeout": trunc,
            "present": agents.present,
            "done": jnp.all(term | trunc),
        }
        mix = getattr(self.unwrapped, "mixture", None)
        if mix is not None:  # (E,) one-hot of the world's mixture entry (-1: none of them)
            entry = innermost_state(inner).world.entry
            info["episode"]["entry"] = jnp.arange(mix.size) == entry
        return obs, EpisodeStatsState(inner, ret, length), reward, term, trunc, info


def entry_stats(episode: dict, done: jax.Array) -> dict:
    """Per mixture entry e, sums over one step of W worlds x N agents: ``mix/<e>/episodes``,
    ``mix/<e>/success_sum``, ``mix/<e>/collision_sum`` (empty without a mixture).

    Args:
        episode: ``info["episode"]`` of a batch (its ``entry`` (W, E) one-hot).
        done: (W, N) float, 1 where an agent's episode is counted this step.
    """
    if "entry" not in episode:
        return {}
    onehot = episode["entry"].astype(jnp.float32)  # (W, E)
    per = lambda x: jnp.einsum("wn,we->e", done * x, onehot)  # (E,)
    n, s, c = per(1.0), per(episode["success"]), per(episode["collision"])
    out = {}
    for e in range(onehot.shape[-1]):
        out.update(
            {
                f"mix/{e}/episodes": n[e],
                f"mix/{e}/success_sum": s[e],
                f"mix/{e}/collision_sum": c[e],
            }
        )
    return out
