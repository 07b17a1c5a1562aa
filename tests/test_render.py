import jax

import jaxnav
from jaxnav.render import rollout, save_gif, save_png


def test_png_and_gif_written(tmp_path):
    cfg = jaxnav.load_config(None, ["env.num_agents=2", "env.lidar.num_beams=4", "env.max_steps=3"])
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    policy = lambda k, obs: jax.random.uniform(k, (2, 2), minval=-1, maxval=1)
    states, _ = rollout(env, params, policy, jax.random.PRNGKey(0), 3)
    save_png(tmp_path / "a.png", env, params, states)
    save_gif(tmp_path / "a.gif", env, params, states)
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "a.gif").read_bytes()[:3] == b"GIF"
