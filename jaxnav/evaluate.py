"""Batched deterministic evaluation on held-out worlds."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxnav.sim.collision import KIND_NAMES
from jaxnav.sim.env import NavEnv
from jaxnav.sim.types import EnvParams

# Held-out evaluation worlds come from this key stream, never used for training worlds.
EVAL_KEY_OFFSET = 1_000_003


def eval_key(seed: int) -> jax.Array:
    return jax.random.PRNGKey(EVAL_KEY_OFFSET + seed)


def held_out_env(cfg, env: NavEnv, env_params: EnvParams) -> tuple[NavEnv, EnvParams]:
    """The bare env and params of held-out evaluation for ``cfg`` (a :class:`Config`).

    Without ``train.eval_env`` that is the training env itself; with it, a new env whose
    observations and actions must match the training env's, so the same policy runs there.
    """
    if not cfg.train.eval_env:
        return env, env_params
    from jaxnav.config import ConfigError

    try:
        other = NavEnv(cfg.eval_env_config())
    except ConfigError as e:  # NavEnv names env.<key>; the user wrote train.eval_env.<key>
        key = e.key.removeprefix("env.")
        raise ConfigError(f"train.eval_env.{key}", e.message) from None
    for what, a, b in (
        ("observation size", other.obs_size, env.obs_size),
        ("actions", (other.actions, other.num_actions), (env.actions, env.num_actions)),
    ):
        if a != b:
            raise ConfigError(
                "train.eval_env",
                f"{what} {a} differs from training's {b}; keep lidar, observation and actions",
            )
    return other, other.default_params()


def make_evaluate(
    env: NavEnv, env_params: EnvParams, num_worlds: int, max_steps: int
) -> Callable[[Callable[[jax.Array], jax.Array], jax.Array], dict]:
    """Returns ``evaluate(act, key)`` running ``num_worlds`` fresh worlds for one episode.

    ``act(obs (W, N, D)) -> action`` must be a pure (jittable) policy. The result has
    per-agent rates ``success``, ``collision``, ``timeout`` (they sum to 1), ``return``
    (mean episode return), ``time_to_goal`` (mean seconds, successful agents) and
    ``collision/<kind>`` rates.
    """
    # held-out worlds are always generated afresh, never drawn from a training bank
    env_params = env_params.replace(bank=None)
    v_reset = jax.vmap(env.reset, (0, None))
    v_step = jax.vmap(env.step, (0, 0, 0, None))

    def evaluate(act, key):
        obs, state = v_reset(jax.random.split(key, num_worlds), env_params)

        def body(carry, k):
            obs, state, ret, steps = carry
            obs, state, r, _, _, info = v_step(
                jax.random.split(k, num_worlds), state, act(obs), env_params
            )
            active = info["active"]
            return (
                obs,
                state,
                ret + jnp.where(active, r, 0.0),
                steps + active.astype(jnp.int32),
            ), None

        zeros = jnp.zeros((num_worlds, env.num_agents))
        (_, state, ret, steps), _ = jax.lax.scan(
            body,
            (obs, state, zeros, zeros.astype(jnp.int32)),
            jax.random.split(jax.random.fold_in(key, 1), max_steps),
        )
        a = state.agents
        success = a.success.astype(jnp.float32)
        collision = (a.collision > 0).astype(jnp.float32)
        out = {
            "success": jnp.mean(success),
            "collision": jnp.mean(collision),
            "timeout": jnp.mean(1.0 - success - collision),
            "return": jnp.mean(ret),
            "time_to_goal": jnp.sum(steps * success)
            / jnp.maximum(jnp.sum(success), 1.0)
            * env_params.dt,
        }
        for k, name in enumerate(KIND_NAMES[1:], start=1):
            out[f"collision/{name}"] = jnp.mean((a.collision == k).astype(jnp.float32))
        return out

    return evaluate
