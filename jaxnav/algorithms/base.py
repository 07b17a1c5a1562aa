"""What every learner offers and shares.

:class:`Learner` is the interface the host loop (:mod:`jaxnav.runner`), export
(:mod:`jaxnav.export`) and evaluation rely on; :class:`BaseLearner` is the scaffolding
PPO and SAC have in common (update-count rounding, observation normalization, vmapped
reset and batched step, the chunked and whole-run loops;
:class:`jaxnav.algorithms.off_policy.OffPolicyLearner` builds the replay-based loop of
SAC, DQN, TD3 and DDPG on it); :func:`step_stats` is the per-step episode statistics
every learner reports.
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

import jax
import jax.numpy as jnp

from jaxnav.networks.neighbors import raw_neighbors
from jaxnav.networks.normalizer import RunningStats
from jaxnav.wrappers.batched import batched_step
from jaxnav.wrappers.episode_stats import entry_stats

State = Any  # a learner's training state: a pytree with a ``params`` field
Metrics = dict  # name -> array; per update, stacked (K,) along a chunk


@runtime_checkable
class Learner(Protocol):
    """A learner as the host loop, export and evaluation see it.

    One instance serves every seed: the host loop ``jax.vmap``s ``init`` over seed keys
    and runs ``chunk`` over the leading seed axis; the other methods take one seed's
    state unless they say otherwise.
    """

    env_params: Any  # the training env's params (evaluation starts from them)
    num_worlds: int  # W worlds stepped at once
    num_agents: int  # N agents per world
    num_updates: int  # updates in the run, a whole number of chunks
    steps_per_update: int  # world steps per update (the env-step unit of the logs)

    @property
    def normalizes_obs(self) -> bool:
        """Whether ``act`` normalizes observations with the running statistics."""
        ...

    @property
    def policy_kind(self) -> str:
        """How the exported actor's output becomes an action: ``gaussian`` (clip the
        mean), ``gaussian_disc`` (scale the mean into the unit disc), ``tanh_gaussian``
        or ``deterministic_tanh`` (tanh of the mean) or ``categorical`` (argmax of
        logits or Q-values); the heads every consumer runs are
        ``jaxnav.deploy.policy.HEADS`` (rules in ``HEAD_RULES``)."""
        ...

    def init(self, key: jax.Array) -> State:
        """A fresh training state (networks, optimizer, worlds) from one PRNG key."""
        ...

    def chunk(self, state: State) -> tuple[State, Metrics]:
        """``train.updates_per_chunk`` (K) updates in one jittable call. Metrics are
        (K,) arrays: ``loss`` (checked for non-finite values), the :func:`step_stats`
        sums and whatever else the learner logs."""
        ...

    def act(self, actor_params: Any, obs_stats: RunningStats, obs: jax.Array) -> jax.Array:
        """Deterministic actions for raw observations (..., D); pure and jittable."""
        ...

    def policy_params(self, state: State) -> tuple[Any, RunningStats]:
        """(actor parameters, observation statistics): what ``act`` and export need."""
        ...

    def checkpoint_state(self, state: State) -> State:
        """What a checkpoint stores (e.g. the state without its replay buffer)."""
        ...

    def from_checkpoint(self, template: State, saved: State) -> State:
        """A resumable state from a stored one; ``template`` is a fresh ``init`` state."""
        ...

    def describe(self, state: State) -> str | None:
        """A line for the log at the start of a run, or None. ``state`` is the
        seed-batched state the host loop holds."""
        ...


def whole_chunks(total_steps: int, steps_per_update: int, updates_per_chunk: int) -> int:
    """Updates needed for ``total_steps`` world steps, rounded up to whole chunks."""
    k = updates_per_chunk
    return math.ceil(total_steps / steps_per_update / k) * k


class BaseLearner:
    """Shared scaffolding of the learners; subclasses define ``init(key)`` and
    ``update(state) -> (state, metrics)`` and keep ``params["actor"]`` and
    ``obs_stats`` in their state.

    Args:
        cfg: the whole run's Config.
        env, env_params: the (wrapped) training env and its params.
        num_steps: world steps per world per update.
        normalize_obs: whether observations are normalized by running statistics.
    """

    def __init__(self, cfg, env, env_params, num_steps: int, normalize_obs: bool):
        self.cfg, self.env, self.env_params = cfg, env, env_params
        self.num_worlds = cfg.env.num_worlds
        self.num_agents = env.num_agents
        self.steps_per_update = num_steps * self.num_worlds
        # Training runs whole chunks: total_steps is rounded up to a whole chunk.
        self.num_updates = whole_chunks(
            cfg.train.total_steps, self.steps_per_update, cfg.train.updates_per_chunk
        )
        self.normalizes_obs = normalize_obs
        # a set encoder of the neighbour slots reads them un-normalized (K-agnostic)
        self._raw_block = None
        if cfg.network.neighbors != "flat":
            self._raw_block = env.layout.slices["neighbors"]
        self._v_reset = jax.vmap(env.reset, (0, None))
        self._v_step = batched_step(env)  # vmapped step; only finished worlds reset

    # -- worlds -------------------------------------------------------------------
    def reset_worlds(self, key: jax.Array):
        """(obs (W, N, D), env_state) of W fresh worlds."""
        return self._v_reset(jax.random.split(key, self.num_worlds), self.env_params)

    def step_worlds(self, key: jax.Array, env_state, action: jax.Array):
        """One step of every world (finished worlds reset): the env's step outputs."""
        return self._v_step(
            jax.random.split(key, self.num_worlds), env_state, action, self.env_params
        )

    # -- policy -------------------------------------------------------------------
    def normalize(self, stats: RunningStats, obs: jax.Array) -> jax.Array:
        if not self.normalizes_obs:
            return obs
        if self._raw_block is not None:
            stats = raw_neighbors(stats, self._raw_block)
        return stats.normalize(obs)

    def policy_params(self, state) -> tuple[Any, RunningStats]:
        return state.params["actor"], state.obs_stats

    def checkpoint_state(self, state):
        return state

    def from_checkpoint(self, template, saved):
        return saved

    def describe(self, state) -> str | None:
        return None

    # -- loops --------------------------------------------------------------------
    def chunk(self, state):
        """``train.updates_per_chunk`` updates in one jittable call; metrics stacked."""
        return jax.lax.scan(
            lambda s, _: self.update(s), state, None, length=self.cfg.train.updates_per_chunk
        )

    def train(self, key: jax.Array):
        """The whole run as one jittable function (``jax.vmap`` it over seeds)."""
        state = self.init(key)
        return jax.lax.scan(lambda s, _: self.update(s), state, None, length=self.num_updates)


def step_stats(info: dict, reward: jax.Array) -> dict:
    """Sums over one vectorized step (W worlds, N agents) that the host loop turns into
    episode means: finished episodes (per agent, counted when their world ends), their
    return/success/collision/timeout/length sums, active agent-steps, every weighted
    reward term as ``reward/<name>`` summed over active agent-steps and, in a world
    mixture, the per-entry sums of :func:`jaxnav.wrappers.episode_stats.entry_stats`.
    Absent slots (``env.agents_range``) are no episodes."""
    ep, active = info["episode"], info["active"]
    done = jnp.broadcast_to(ep["done"][:, None], reward.shape).astype(jnp.float32)
    if "present" in ep:
        done = done * ep["present"]
    return {
        **entry_stats(ep, done),
        "episodes": jnp.sum(done),
        "return_sum": jnp.sum(done * ep["return"]),
        "success_sum": jnp.sum(done * ep["success"]),
        "collision_sum": jnp.sum(done * ep["collision"]),
        "timeout_sum": jnp.sum(done * ep["timeout"]),
        "length_sum": jnp.sum(done * ep["length"]),
        "active_steps": jnp.sum(active),
        **{
            f"reward/{name}": jnp.sum(jnp.where(active, term, 0.0))
            for name, term in info["reward_terms"].items()
        },
    }


def init_over_seeds(init, keys: jax.Array):
    """``init`` (key -> state) for each of ``keys`` (S, 2), stacked on a leading seed axis.

    Seeds are initialized one after another with ``lax.map``, not ``vmap``: a vmapped
    orthogonal initializer becomes a batched QR, and jaxlib 0.10's CPU LAPACK kernel
    splits a batch over the same thread pool that runs it, which deadlocks when every
    pool thread holds such a QR (three seeds of two 256-wide networks on two cores hang
    for good). Initialization is a one-off, so the sequential loop costs nothing.
    """
    return jax.lax.map(init, keys)
