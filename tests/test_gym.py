import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from jaxnav.gym import NavGymEnv, NavVectorEnv  # noqa: E402

SMALL = ["env.lidar.num_beams=8", "env.max_steps=20"]


def test_single_env_passes_gymnasium_checker():
    from gymnasium.utils.env_checker import check_env

    env = NavGymEnv("ppo.yaml", SMALL)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (env.sim.obs_size,) and obs.dtype == np.float32
    for _ in range(25):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        if term or trunc:
            break
    assert term or trunc  # the 20-step time limit at the latest


def test_discrete_single_env_and_multi_robot_rejected():
    env = NavGymEnv("ppo.yaml", [*SMALL, "env.actions=discrete5"])
    assert env.action_space.n == 5
    env.reset(seed=0)
    env.step(1)
    with pytest.raises(Exception, match="env.num_agents"):
        NavGymEnv("ppo.yaml", ["env.num_agents=2"])


def test_vector_env_autoresets_in_the_same_step():
    venv = NavVectorEnv("ppo.yaml", num_envs=4, overrides=SMALL)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (4, venv.sim.obs_size)
    ended = np.zeros(4, bool)
    for _ in range(21):
        obs, r, term, trunc, infos = venv.step(venv.action_space.sample())
        assert r.shape == (4,) and infos["final_obs"].shape == obs.shape
        ended |= infos["_final_obs"]
    assert ended.all()
