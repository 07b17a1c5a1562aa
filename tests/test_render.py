from collections.abc import Callable

import jax
import jax.numpy as jnp
import matplotlib.image as mpimg
import numpy as np
import yaml
from PIL import Image

import jaxnav
from jaxnav.render import rollout, save_gif, save_png

# A 4 x 3 arena with one wall, one pillar and one box; the robot starts facing +x
WORLD = {
    "arena": [4, 3],
    "walls": [[2, 0, 2, 1.5]],
    "pillars": [[3, 2, 0.3]],
    "boxes": [[0.5, 2.0, 1.0, 2.5]],
    "agents": [{"start": [0.5, 0.5], "goal": [3.5, 0.5], "heading": 0.0}],
}
STEPS = 3


def _patches(img: np.ndarray, lim: tuple[float, float, float, float]) -> Callable[..., np.ndarray]:
    """``patch(x, y, r)``: the (2r+1, 2r+1, 3) pixels around data point (x, y). The axes
    frame gives the mapping: the outermost mostly dark columns and rows are the spines at
    the axis limits ``lim`` (xmin, ymin, xmax, ymax)."""
    dark = img.max(-1) < 0.3
    cols = np.flatnonzero(dark.sum(0) > 0.5 * img.shape[0])
    rows = np.flatnonzero(dark.sum(1) > 0.5 * img.shape[1])
    x0, y0, x1, y1 = lim

    def patch(x: float, y: float, r: int = 3) -> np.ndarray:
        i = round(rows[-1] + (y - y0) / (y1 - y0) * (rows[0] - rows[-1]))
        j = round(cols[0] + (x - x0) / (x1 - x0) * (cols[-1] - cols[0]))
        return img[i - r : i + r + 1, j - r : j + r + 1]

    return patch


def test_png_draws_the_world_and_gif_has_every_step(tmp_path):
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(WORLD))
    cfg = jaxnav.load_config(
        None,
        [
            "env.scenario.name=file",
            f"env.scenario.file={tmp_path / 'w.yaml'}",
            "env.scenario.max_boxes=1",
            "env.lidar.num_beams=4",
            f"env.max_steps={STEPS}",
        ],
    )
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    policy = lambda k, obs: jnp.zeros((1, 2))  # creeps forward along y = 0.5
    states, _ = rollout(env, params, policy, jax.random.PRNGKey(0), STEPS)
    save_png(tmp_path / "a.png", env, params, states)
    save_gif(tmp_path / "a.gif", env, params, states)

    img = mpimg.imread(tmp_path / "a.png")[..., :3]
    patch = _patches(img, (-0.1, -0.1, 4.1, 3.1))  # draw_state pads the arena by 0.1
    for x, y in ((0.75, 2.25), (3.0, 2.0)):  # the box and the pillar are filled dim gray
        np.testing.assert_allclose(patch(x, y), 105 / 255, atol=0.02, err_msg=f"{(x, y)}")
    assert (patch(2.0, 1.0).max(-1) < 0.2).any()  # the wall is a black line
    for x, y in ((3.2, 1.2), (1.5, 2.7), (3.0, 2.45), (1.2, 2.25)):  # away from everything
        assert (patch(x, y) > 0.99).all(), (x, y)
    robot_x = float(states.agents.pos[-1, 0, 0])
    for x, y in ((robot_x, 0.43), (3.5, 0.5)):  # the robot (below its heading tick), its goal
        r, _, b = patch(x, y, 1).reshape(-1, 3).mean(0)
        assert b > r + 0.2, (x, y)  # tab:blue
    assert Image.open(tmp_path / "a.gif").n_frames == STEPS + 1
