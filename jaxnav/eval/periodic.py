"""The training loop's held-out evaluation, on the same rollout as ``jaxnav.eval``."""

from __future__ import annotations

from collections.abc import Callable

import jax

from jaxnav.config import Config, ConfigError
from jaxnav.eval.rollout import eval_env, make_rollout, summary
from jaxnav.sim.types import EnvParams


def held_out_env(cfg: Config, train_env) -> tuple[object, EnvParams]:
    """The env and params of held-out evaluation for ``cfg``: the configured wrapper
    stack without autoreset, over fresh worlds of ``env`` with ``train.eval_env`` merged
    in. Its observations and actions must match the training env's (``train_env``), so
    the same policy runs there.
    """
    try:
        env, params = eval_env(cfg.eval_env_config())
    except ConfigError as e:  # NavEnv names env.<key>; the user wrote train.eval_env.<key>
        if not cfg.train.eval_env:
            raise
        key = e.key.removeprefix("env.")
        raise ConfigError(f"train.eval_env.{key}", e.message) from None
    for what, a, b in (
        ("observation size", env.obs_size, train_env.obs_size),
        (
            "actions",
            (env.actions, env.num_actions),
            (train_env.actions, train_env.num_actions),
        ),
    ):
        if a != b:
            raise ConfigError(
                "train.eval_env",
                f"{what} {a} differs from training's {b}; keep lidar, observation and actions",
            )
    return env, params


def make_periodic_evaluate(
    env, params: EnvParams, num_worlds: int, max_steps: int
) -> Callable[[Callable[[jax.Array], jax.Array], jax.Array], dict]:
    """``evaluate(act, key) -> rates`` (see :func:`jaxnav.eval.rollout.summary`):
    ``num_worlds`` fresh worlds from ``key`` under the observation-only policy
    ``act(obs (N, D)) -> action``, one episode each."""
    dt = float(env.unwrapped.cfg.dt)

    def evaluate(act, key):
        run = make_rollout(env, params, lambda k, o, s, p: act(o), max_steps, trajectories=False)
        return summary(run(jax.random.split(key, num_worlds)), dt)

    return evaluate
