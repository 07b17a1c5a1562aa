"""jaxnav: a JAX-native, massively parallel simulator and trainer for learned robot
navigation and decentralized multi-robot collision avoidance."""

from __future__ import annotations

from jaxnav.config import Config, ConfigError, EnvConfig, load_config

__version__ = "0.1.0"


def make_env(cfg: EnvConfig, wrap: bool = True, bank_key=None, pedestrian_policy=None):
    """Build the env and its default params from an ``EnvConfig``.

    Args:
        cfg: the ``env`` section of a config.
        wrap: apply the configured wrapper stack (episode statistics, autoreset); False
            returns the bare :class:`jaxnav.sim.NavEnv`.
        bank_key: PRNG key for the world bank when ``cfg.scenario.bank_size > 0``
            (default: key 0).
        pedestrian_policy: for ``scenario.pedestrian_motion=policy``, a pure function
            ``(key, state, params) -> (M, 2)`` desired pedestrian velocities (m/s); see
            :data:`jaxnav.sim.env.PedestrianPolicy`.

    Returns:
        (env, params).
    """
    import jax

    from jaxnav.sim.env import NavEnv
    from jaxnav.wrappers import wrap as wrap_env

    env = NavEnv(cfg, pedestrian_policy)
    params = env.default_params()
    if cfg.scenario.bank_size > 0:
        key = jax.random.PRNGKey(0) if bank_key is None else bank_key
        params = env.make_bank(key, params, cfg.scenario.bank_size)
    return (wrap_env(env, cfg) if wrap else env), params


__all__ = ["Config", "ConfigError", "EnvConfig", "__version__", "load_config", "make_env"]
