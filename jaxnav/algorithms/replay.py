"""The on-device replay of every off-policy learner (SAC, DQN, TD3, DDPG).

* :class:`ReplayBuffer`: a static-capacity ring of any transition pytree inside the
  training state, sampled uniformly or, with ``priority`` set, proportionally to
  ``priority ** alpha`` (prioritized replay, Schaul et al. 2016) with importance
  weights ``(size * P(i)) ** -beta`` normalized by their largest possible value.
* :class:`Transition` / :class:`NStepTransition` and :func:`nstep`: the one-step
  records of the last ``n`` steps (a window) folded into the n-step transition the
  buffer stores. Each one-step record holds the true next observation (``final_obs`` on
  autoreset) and two flags: ``term`` (terminated: collision or goal, no bootstrap) and
  ``boundary`` (terminated or truncated: the n-step sum stops there). A timeout is a
  boundary but not a termination, so its target bootstraps from the observation the
  episode was cut at.

Transitions are written at ``(ptr + i) % capacity`` with ``.at[].set`` (in place when
the state is donated to the jitted update).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayBuffer:
    data: Any  # the transition pytree, every leaf (capacity, ...)
    ptr: jax.Array  # () int32 next write position
    size: jax.Array  # () int32 filled slots
    priority: jax.Array | None = None  # (capacity,) p_i ** alpha; None: uniform replay
    max_priority: jax.Array | None = None  # () largest p_i ** alpha seen (new slots get it)

    @classmethod
    def create(cls, capacity: int, example: Any, prioritized: bool = False) -> ReplayBuffer:
        """Empty buffer whose slots have the shapes/dtypes of one ``example`` transition."""
        data = jax.tree_util.tree_map(
            lambda x: jnp.zeros((capacity, *jnp.shape(x)), jnp.asarray(x).dtype), example
        )
        zero = jnp.zeros((), jnp.int32)
        if not prioritized:
            return cls(data, zero, zero)
        return cls(data, zero, zero, jnp.zeros((capacity,)), jnp.ones(()))

    @property
    def capacity(self) -> int:
        return jax.tree_util.tree_leaves(self.data)[0].shape[0]

    @property
    def prioritized(self) -> bool:
        return self.priority is not None

    def add(self, batch: Any, valid: jax.Array | None = None) -> ReplayBuffer:
        """Append a batch of transitions (leading axis B <= capacity), wrapping around;
        with prioritization they enter at the largest priority seen, or at 0 (never
        drawn) where ``valid`` (B,) is False (e.g. masked transitions of finished agents)."""
        n = jax.tree_util.tree_leaves(batch)[0].shape[0]
        cap = self.capacity
        idx = (self.ptr + jnp.arange(n)) % cap
        data = jax.tree_util.tree_map(lambda d, x: d.at[idx].set(x), self.data, batch)
        prio = self.priority
        if prio is not None:
            new = jnp.broadcast_to(self.max_priority, (n,))
            prio = prio.at[idx].set(new if valid is None else jnp.where(valid, new, 0.0))
        return self.replace(
            data=data,
            ptr=(self.ptr + n) % cap,
            size=jnp.minimum(self.size + n, cap),
            priority=prio,
        )

    def sample(self, key: jax.Array, batch_size: int, beta: jax.Array | float = 1.0):
        """``(transitions, indices, weights)``: ``batch_size`` slots drawn with
        replacement from the filled ones; uniformly (weights 1), or proportionally to
        their priority (stratified: one draw per equal slice of the total) with
        importance weights ``(size * P(i)) ** -beta / max_j (size * P(j)) ** -beta``
        (the max over slots that can be drawn)."""
        if self.priority is None:
            idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(self.size, 1))
            weights = jnp.ones((batch_size,))
        else:
            idx, weights = self._prioritized_indices(key, batch_size, beta)
        return jax.tree_util.tree_map(lambda d: d[idx], self.data), idx, weights

    def probabilities(self) -> jax.Array:
        """(capacity,) sampling probability of every slot (0 for empty slots)."""
        filled = jnp.arange(self.capacity) < self.size
        p = jnp.where(filled, self.priority, 0.0)
        return p / jnp.maximum(jnp.sum(p), 1e-12)

    def _prioritized_indices(self, key, batch_size, beta):
        filled = jnp.arange(self.capacity) < self.size
        p = jnp.where(filled, self.priority, 0.0)
        cdf = jnp.cumsum(p)
        total = cdf[-1]
        u = (jnp.arange(batch_size) + jax.random.uniform(key, (batch_size,))) / batch_size
        idx = jnp.searchsorted(cdf, u * total, side="right")
        idx = jnp.minimum(idx, jnp.maximum(self.size - 1, 0))
        n = jnp.maximum(self.size, 1).astype(jnp.float32)
        prob = p[idx] / jnp.maximum(total, 1e-12)
        p_min = jnp.min(jnp.where(p > 0, p, jnp.inf)) / jnp.maximum(total, 1e-12)
        w = (n * jnp.maximum(prob, 1e-12)) ** (-beta)
        w_max = (n * jnp.maximum(p_min, 1e-12)) ** (-beta)
        return idx, w / w_max

    def update_priorities(
        self, idx: jax.Array, td_error: jax.Array, alpha: float, eps: float
    ) -> ReplayBuffer:
        """Set the priorities of the sampled slots ``idx`` to (|td_error| + eps) ** alpha
        (a slot drawn twice keeps one of its values)."""
        if self.priority is None:
            return self
        p = (jnp.abs(td_error) + eps) ** alpha
        return self.replace(
            priority=self.priority.at[idx].set(p),
            max_priority=jnp.maximum(self.max_priority, jnp.max(p)),
        )


def per_beta(beta0: float, env_steps: jax.Array, total_steps: int) -> jax.Array:
    """The importance-sampling exponent, annealed linearly from ``beta0`` to 1 over the run."""
    frac = jnp.minimum(env_steps.astype(jnp.float32) / max(total_steps, 1), 1.0)
    return beta0 + (1.0 - beta0) * frac


class Transition(NamedTuple):
    """One step of M = W * N agents, flattened (M, ...); the n-step window stacks the
    last ``n`` of them to (n, M, ...)."""

    obs: jax.Array  # (M, D) raw observation acted on
    action: jax.Array  # (M, 2) continuous action in [-1, 1], or (M,) int discrete
    reward: jax.Array  # (M,)
    term: jax.Array  # (M,) bool: terminated (no bootstrap)
    boundary: jax.Array  # (M,) bool: terminated or truncated (n-step returns stop here)
    next_obs: jax.Array  # (M, D) true next raw observation (final_obs on autoreset)
    active: jax.Array  # (M,) bool: the agent was still in its episode


class NStepTransition(NamedTuple):
    """What the replay buffer stores: an n-step transition, (M, ...) when written and
    (capacity, ...) / (batch, ...) in the buffer and its samples."""

    obs: jax.Array  # (M, D) raw observation at the window's start
    action: jax.Array  # (M, ...) action taken there
    reward: jax.Array  # (M,) discounted reward sum up to the first boundary (or n steps)
    term: jax.Array  # (M,) bool: the last step used terminated
    boundary: jax.Array  # (M,) bool: the last step used ended its episode
    next_obs: jax.Array  # (M, D) raw observation after the last step used
    active: jax.Array  # (M,) bool: a real transition (loss mask)
    discount: jax.Array  # (M,) gamma ** (steps used): the bootstrap's discount


def empty_window(example: Transition, n: int, m: int) -> Transition:
    """A window of ``n`` all-zero steps of ``m`` agents shaped like one agent's ``example``."""
    return jax.tree_util.tree_map(lambda x: jnp.zeros((n, m, *x.shape), x.dtype), example)


def push(window: Transition, step: Transition) -> Transition:
    """The window with its oldest step dropped and ``step`` appended."""
    return jax.tree_util.tree_map(lambda w, x: jnp.concatenate([w[1:], x[None]]), window, step)


def nstep(window: Transition, gamma: float) -> NStepTransition:
    """The n-step transition starting at the oldest entry of the window (n, M, ...):
    ``reward = sum_{k <= e} gamma**k r_k`` up to the first boundary ``e`` (or n - 1),
    ``next_obs``/``term`` of step ``e`` and ``discount = gamma ** (e + 1)``. With n = 1
    it is the one-step transition with discount gamma."""
    n = window.reward.shape[0]
    alive = jnp.ones_like(window.reward[0])
    ret = jnp.zeros_like(alive)
    end = jnp.zeros_like(alive, dtype=jnp.int32) + (n - 1)
    found = jnp.zeros_like(alive, dtype=bool)
    for k in range(n):
        ret = ret + alive * (gamma**k) * window.reward[k]
        stop = window.boundary[k] & ~found
        end = jnp.where(stop, k, end)
        found = found | stop
        alive = alive * (1.0 - window.boundary[k].astype(jnp.float32))

    def pick(x):
        at = end.reshape(1, -1, *([1] * (x.ndim - 2)))
        return jnp.take_along_axis(x, at, axis=0)[0]

    return NStepTransition(
        obs=window.obs[0],
        action=window.action[0],
        reward=ret,
        term=pick(window.term),
        boundary=pick(window.boundary),
        next_obs=pick(window.next_obs),
        active=window.active[0],
        discount=gamma ** (end.astype(jnp.float32) + 1.0),
    )
