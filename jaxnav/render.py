"""Pictures of worlds and rollouts (matplotlib; PNG frames and GIF animations)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.eval.pictures import COLORS as _COLORS  # one palette for all pictures
from jaxnav.sim.env import NavEnv
from jaxnav.sim.raycast import beam_offsets
from jaxnav.sim.types import EnvParams, EnvState
from jaxnav.wrappers import innermost_state


def rollout(
    env,
    params: EnvParams,
    policy: Callable[[jax.Array, jax.Array], jax.Array],
    key: jax.Array,
    steps: int,
) -> tuple[EnvState, dict]:
    """Run one world for ``steps`` steps under jit. ``policy(key, obs) -> action``.

    Returns the bare states stacked over time (leading axis ``steps + 1``) and the
    infos stacked over ``steps``.
    """

    def body(carry, k):
        obs, state = carry
        k_act, k_step = jax.random.split(k)
        obs, state, _, _, _, info = env.step(k_step, state, policy(k_act, obs), params)
        return (obs, state), (innermost_state(state), info)

    @jax.jit
    def run(key):
        k_reset, k_run = jax.random.split(key)
        obs, state = env.reset(k_reset, params)
        _, (states, infos) = jax.lax.scan(body, (obs, state), jax.random.split(k_run, steps))
        first = jax.tree_util.tree_map(lambda x: x[None], innermost_state(state))
        return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), first, states), infos

    return run(key)


def draw_grid(ax, grids, g: int) -> None:
    """Draw map ``g`` of ``grids`` (:class:`jaxnav.sim.grid.GridMaps`): blocked cells
    dark grey, free cells white, in world coordinates."""
    from jaxnav.sim.grid import map_cells

    res = float(grids.resolution[g])
    blocked = map_cells(grids, g)
    h, w = blocked.shape
    x0, y0 = np.asarray(grids.origin[g], float)
    ax.imshow(
        blocked,
        origin="lower",
        cmap="Greys",
        vmin=0,
        vmax=1.4,
        extent=(x0, x0 + w * res, y0, y0 + h * res),
        interpolation="nearest",
        zorder=0,
    )


def draw_state(
    ax,
    env: NavEnv,
    params: EnvParams,
    state: EnvState,
    trail: np.ndarray | None = None,
    rays: bool = True,
) -> None:
    """Draw one world: walls, pillars, boxes, robots (heading tick), goals, lidar rays, trails.

    ``state`` is a bare EnvState of one world (NumPy or JAX leaves); ``trail`` (T, N, 2).
    """
    import matplotlib.patches as mpatches

    w = state.world
    b = np.asarray(w.bounds)
    ax.set_xlim(b[0] - 0.1, b[2] + 0.1)
    ax.set_ylim(b[1] - 0.1, b[3] + 0.1)
    ax.set_aspect("equal")
    if params.grids is not None and int(w.grid) >= 0:
        draw_grid(ax, params.grids, int(w.grid))
    for s, m in zip(np.asarray(w.segments), np.asarray(w.segment_mask)):
        if m:
            ax.plot([s[0], s[2]], [s[1], s[3]], color="black", lw=2)
    for c, m in zip(np.asarray(w.circles), np.asarray(w.circle_mask)):
        if m:
            ax.add_patch(mpatches.Circle(c[:2], c[2], color="dimgray"))
    for bx, m in zip(np.asarray(w.boxes), np.asarray(w.box_mask)):
        if m:
            ax.add_patch(mpatches.Rectangle(bx[:2], *(bx[2:] - bx[:2]), color="dimgray"))
    a = state.agents
    pos, theta, radius = np.asarray(a.pos), np.asarray(a.theta), np.asarray(a.radius)
    present = np.asarray(a.present)  # absent slots (env.agents_range) are not drawn
    if rays:
        offsets = np.asarray(beam_offsets(env.num_beams, params.lidar.fov))
        ranges = np.asarray(state.scans)[:, -1]
        for i in np.flatnonzero(present):
            ang = theta[i] + offsets
            ends = pos[i] + ranges[i][:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
            for e in ends:
                ax.plot([pos[i, 0], e[0]], [pos[i, 1], e[1]], color="red", lw=0.3, alpha=0.5)
    for i in np.flatnonzero(present):
        col = _COLORS[i % len(_COLORS)]
        if trail is not None:
            ax.plot(trail[:, i, 0], trail[:, i, 1], color=col, lw=1, alpha=0.7)
        ax.add_patch(mpatches.Circle(pos[i], radius[i], color=col, alpha=0.8))
        tip = pos[i] + radius[i] * np.array([np.cos(theta[i]), np.sin(theta[i])])
        ax.plot([pos[i, 0], tip[0]], [pos[i, 1], tip[1]], color="white", lw=1.5)
        g = np.asarray(a.goal)[i]
        ax.plot(g[0], g[1], marker="*", color=col, markersize=12, markeredgecolor="black")
    for p, r, m in zip(
        np.asarray(state.peds.pos), np.asarray(state.peds.radius), np.asarray(state.peds.mask)
    ):
        if m:
            ax.add_patch(mpatches.Circle(p, r, color="gold", alpha=0.8))


def _frame(states: EnvState, t: int) -> EnvState:
    return jax.tree_util.tree_map(lambda x: np.asarray(x[t]), states)


def save_png(
    path: str | Path, env: NavEnv, params: EnvParams, states: EnvState, t: int = -1
) -> None:
    """PNG of step ``t`` of stacked states, with the trajectory so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pos = np.asarray(states.agents.pos)
    t = t % pos.shape[0]
    fig, ax = plt.subplots(figsize=(5, 5))
    draw_state(ax, env, params, _frame(states, t), trail=pos[: t + 1])
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def save_gif(
    path: str | Path, env: NavEnv, params: EnvParams, states: EnvState, fps: int = 10
) -> None:
    """Animated GIF of stacked states (one frame per step)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    pos = np.asarray(states.agents.pos)
    fig, ax = plt.subplots(figsize=(5, 5))

    def update(t):
        ax.clear()
        draw_state(ax, env, params, _frame(states, t), trail=pos[: t + 1])
        ax.set_title(f"t = {t * float(params.dt):.1f} s")

    anim = FuncAnimation(fig, update, frames=pos.shape[0])
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
