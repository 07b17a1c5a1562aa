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
            :data:`jaxnav.sim.env.PedestrianPolicy`. Default: ORCA pedestrians that
            treat the robots as pedestrians too, keeping ``scenario.pedestrian_margin``
            from them (the crowd suites' model), so training, evaluation and the gym see
            the same crowd.

    Returns:
        (env, params).
    """
    import jax

    from jaxnav.sim.env import NavEnv
    from jaxnav.wrappers import wrap as wrap_env

    if pedestrian_policy is None and cfg.scenario.pedestrian_motion == "policy":
        from jaxnav.baselines.orca import orca_pedestrian_policy
        from jaxnav.sim.dynamics import robot_limits

        pedestrian_policy = orca_pedestrian_policy(
            robot_limits(cfg.dynamics, cfg.robot).kind,
            robot_margin=cfg.scenario.pedestrian_margin,
        )
    env = NavEnv(cfg, pedestrian_policy)
    params = env.default_params()
    if cfg.scenario.bank_size > 0:
        key = jax.random.PRNGKey(0) if bank_key is None else bank_key
        params = env.make_bank(key, params, cfg.scenario.bank_size)
    return (wrap_env(env, cfg) if wrap else env), params


__all__ = ["Config", "ConfigError", "EnvConfig", "__version__", "load_config", "make_env"]
