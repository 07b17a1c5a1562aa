"""Gymnasium interop (``pip install 'jaxnav[gym]'``): the simulator as a
``gymnasium.Env`` for one robot and a ``gymnasium.vector.VectorEnv`` over vmapped worlds,
so Stable-Baselines3-style code can train on it and be compared.

    from jaxnav.gym import NavGymEnv, NavVectorEnv
    env = NavGymEnv("ppo.yaml")                    # one world, one robot
    venv = NavVectorEnv("ppo.yaml", num_envs=64)   # 64 worlds, autoreset in the same step
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

import jaxnav
from jaxnav.config import ConfigError
from jaxnav.wrappers.batched import batched_step

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("jaxnav.gym needs gymnasium: pip install 'jaxnav[gym]'") from e


def _load(config: str | None, overrides: Sequence[str]):
    cfg = jaxnav.load_config(_policy_config(config), list(overrides))
    if cfg.env.num_agents != 1:
        raise ConfigError("env.num_agents", "the gymnasium envs drive one robot per world")
    return cfg


def _policy_config(config: str | None):
    """``config`` itself, or for a shipped policy's name (``turtlebot3-generalist``) or a
    ``policy.npz``, the env the policy trained in (from its ``policy.json``)."""
    from jaxnav.deploy.resolve import shipped_policies

    if config is None or not (config in shipped_policies() or str(config).endswith(".npz")):
        return config
    from jaxnav.deploy import load_policy

    return {"env": load_policy(config).meta["env"]}


def _spaces(env):
    obs = spaces.Box(-np.inf, np.inf, (env.obs_size,), np.float32)
    if env.num_actions is None:
        return obs, spaces.Box(-1.0, 1.0, (2,), np.float32)
    return obs, spaces.Discrete(env.num_actions)


def _info(info: dict, i=0) -> dict:
    return {"success": bool(info["success"][i]), "collision_kind": int(info["collision_kind"][i])}


class NavGymEnv(gymnasium.Env):
    """One robot in one world; episodes end on goal, collision (terminated) or the time
    limit (truncated). Observations and actions as in the README's layout.

    ``config``: a config file or shipped config's name, or a policy (a ``policy.npz`` or a
    shipped name such as ``"turtlebot3-generalist"``) for the worlds it trained in."""

    metadata = {"render_modes": []}

    def __init__(self, config: str | None = "ppo.yaml", overrides: Sequence[str] = ()):
        cfg = _load(config, overrides)
        self.sim, self.params = jaxnav.make_env(cfg.env, wrap=False)
        self.observation_space, self.action_space = _spaces(self.sim)
        self._reset = jax.jit(self.sim.reset)
        self._step = jax.jit(self.sim.step)
        self._state = None
        self._key = jax.random.PRNGKey(0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._key = jax.random.PRNGKey(int(self.np_random.integers(2**31 - 1)))
        self._key, k = jax.random.split(self._key)
        obs, self._state = self._reset(k, self.params)
        return np.asarray(obs[0]), {}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if self.sim.num_actions is None:
            a = jnp.asarray(np.asarray(action, np.float32).reshape(1, 2))
        else:
            a = jnp.asarray(np.asarray(action, np.int32).reshape(1))
        self._key, k = jax.random.split(self._key)
        obs, self._state, r, term, trunc, info = self._step(k, self._state, a, self.params)
        return (
            np.asarray(obs[0]),
            float(r[0]),
            bool(term[0]),
            bool(trunc[0]),
            _info(jax.device_get(info)),
        )


class NavVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` worlds stepped as one jitted, vmapped call. Finished worlds reset in
    the same step; the observation they ended with is in ``infos["final_obs"]`` (rows
    marked by ``infos["_final_obs"]``)."""

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}

    def __init__(
        self, config: str | None = "ppo.yaml", num_envs: int = 16, overrides: Sequence[str] = ()
    ):
        cfg = _load(config, overrides)
        env, self.params = jaxnav.make_env(cfg.env)  # episode stats + autoreset
        self.sim = env.unwrapped
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.sim)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, num_envs)
        self._reset = jax.jit(jax.vmap(env.reset, (0, None)))
        self._step = jax.jit(batched_step(env))  # resets only the worlds that finished
        self._state = None
        self._key = jax.random.PRNGKey(0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, k = jax.random.split(self._key)
        obs, self._state = self._reset(jax.random.split(k, self.num_envs), self.params)
        return np.asarray(obs[:, 0]), {}

    def step(self, actions):
        if self.sim.num_actions is None:
            a = jnp.asarray(np.asarray(actions, np.float32).reshape(self.num_envs, 1, 2))
        else:
            a = jnp.asarray(np.asarray(actions, np.int32).reshape(self.num_envs, 1))
        self._key, k = jax.random.split(self._key)
        obs, self._state, r, term, trunc, info = self._step(
            jax.random.split(k, self.num_envs), self._state, a, self.params
        )
        info = jax.device_get(info)
        infos = {
            "final_obs": np.asarray(info["final_obs"][:, 0]),
            "_final_obs": np.asarray(info["world_done"]),
            "success": np.asarray(info["success"][:, 0]),
            "collision_kind": np.asarray(info["collision_kind"][:, 0]),
        }
        return (
            np.asarray(obs[:, 0]),
            np.asarray(r[:, 0]),
            np.asarray(term[:, 0]),
            np.asarray(trunc[:, 0]),
            infos,
        )
