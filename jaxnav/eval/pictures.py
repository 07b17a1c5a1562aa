"""Pictures of an evaluation: trajectory grids, episode GIFs, observation embeddings,
controller comparisons and markdown tables (matplotlib, NumPy only).

Every plotting function writes one file (PNG, or GIF for :func:`save_gif`) and returns its
path; figures are closed after saving. Maps use equal aspect and metres; times are seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxnav.eval.trajectory import Trajectories

__all__ = [
    "OUTCOMES",
    "episode_outcomes",
    "markdown_table",
    "pca_2d",
    "plot_comparison",
    "plot_embedding",
    "plot_reachable",
    "plot_trajectories",
    "save_gif",
]

# the robots' colours (jaxnav.render uses them too)
COLORS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
    "tab:gray",
)
# jaxnav.sim.collision.KIND_NAMES (copied: importing it pulls in JAX; a test checks they agree)
_KIND_NAMES = ("none", "wall", "pillar", "agent", "pedestrian", "bounds")
OUTCOMES = ("success", "collision", "timeout")
_OUTCOMECOLORS = {"success": "tab:green", "collision": "tab:red", "timeout": "tab:orange"}
_OBSTACLE = "dimgray"
_PED = "gold"  # pedestrians in the GIF, as in jaxnav.render
# trajectory maps: viridis ends in yellow, so pedestrians there are grey, not gold
_PED_MAP = "silver"
_TIME_CMAP = "viridis"
_DPI = 120


def _pyplot() -> Any:
    """pyplot on the headless Agg backend (files only, never a window)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ----------------------------------------------------------------------------- outcomes


def _kind_name(kind: int) -> str:
    return _KIND_NAMES[kind] if 0 <= kind < len(_KIND_NAMES) else f"kind {kind}"


def episode_outcomes(traj: Trajectories) -> list[str]:
    """Label of each episode, (E,) strings: ``"success"`` if every agent reached its goal,
    ``"collision (kind, ...)"`` if any agent collided (its kinds, in agent order), else
    ``"timeout"``."""
    out = []
    for e in range(traj.num_episodes):
        kinds = [int(k) for k in traj.collision_kind[e] if int(k) > 0]
        if kinds:
            names = list(dict.fromkeys(_kind_name(k) for k in kinds))
            out.append(f"collision ({', '.join(names)})")
        elif bool(np.all(traj.success[e])):
            out.append("success")
        else:
            out.append("timeout")
    return out


def _base_outcome(label: str | int) -> str:
    """``"collision (wall)"`` -> ``"collision"``; ints index :data:`OUTCOMES`."""
    if isinstance(label, (int, np.integer)):
        return OUTCOMES[int(label)] if 0 <= int(label) < len(OUTCOMES) else str(label)
    return str(label).split(" (")[0]


def _pick_episodes(labels: list[str], max_panels: int) -> list[int]:
    """Up to ``max_panels // 2`` successes (evenly spread over the episode index) and as
    many failures (taken round-robin over their labels, so every failure kind shows).
    Slots one side cannot fill go to the other; returned in that order, each sorted."""
    succ = [e for e, lab in enumerate(labels) if lab == "success"]
    by_label: dict[str, list[int]] = {}
    for e, lab in enumerate(labels):
        if lab != "success":
            by_label.setdefault(lab, []).append(e)
    fail: list[int] = []
    queues = [list(v) for v in by_label.values()]
    while any(queues):
        for q in queues:
            if q:
                fail.append(q.pop(0))
    half = max_panels // 2
    n_fail = min(len(fail), max(half, max_panels - len(succ)))
    n_succ = min(len(succ), max_panels - n_fail)

    def spread(xs: list[int], n: int) -> list[int]:
        if n >= len(xs):
            return list(xs)
        return [xs[i] for i in np.linspace(0, len(xs) - 1, n).round().astype(int)]

    # failures keep their round-robin order (first n cover every kind); successes spread
    return sorted(spread(succ, n_succ)) + sorted(fail[:n_fail])


# ----------------------------------------------------------------------------- the map


def _draw_world(ax: Any, world: Mapping[str, np.ndarray], e: int, pad: float = 0.1) -> None:
    """Arena bounds, walls (black), pillars and boxes (grey) of episode ``e``."""
    import matplotlib.patches as mpatches

    b = np.asarray(world["bounds"][e], dtype=float)
    ax.add_patch(
        mpatches.Rectangle(b[:2], b[2] - b[0], b[3] - b[1], fill=False, ec="black", lw=1.2)
    )
    for s, m in zip(world["segments"][e], world["segment_mask"][e]):
        if m:
            ax.plot([s[0], s[2]], [s[1], s[3]], color="black", lw=2.5, solid_capstyle="round")
    for c, m in zip(world["circles"][e], world["circle_mask"][e]):
        if m:
            ax.add_patch(mpatches.Circle(c[:2], c[2], color=_OBSTACLE))
    if "boxes" in world:
        for bx, m in zip(world["boxes"][e], world["box_mask"][e]):
            if m:
                ax.add_patch(mpatches.Rectangle(bx[:2], *(bx[2:] - bx[:2]), color=_OBSTACLE))
    ax.set_xlim(b[0] - pad, b[2] + pad)
    ax.set_ylim(b[1] - pad, b[3] + pad)
    ax.set_aspect("equal")


def _episode_end(traj: Trajectories, e: int) -> int:
    """Last recorded frame of episode ``e`` worth drawing: when its last agent finished
    (agents are frozen afterwards), at least one step."""
    return int(np.clip(np.max(traj.steps[e]), 1, traj.pos.shape[1] - 1))


def _draw_episode(
    ax: Any,
    traj: Trajectories,
    e: int,
    norm: Any,
    astar: Mapping[tuple[int, int], np.ndarray] | None,
    goal_tolerance: float | None,
    disc_every: float,
) -> Any:
    """One trajectory panel; returns the last time-coloured LineCollection (colorbar)."""
    import matplotlib.patches as mpatches
    from matplotlib.collections import LineCollection

    _draw_world(ax, traj.world, e)
    end = _episode_end(traj, e)
    dt = float(traj.dt)
    # pedestrians under the robots: thin grey path, disc where they stand at the end
    for m in range(traj.ped_pos.shape[2]):
        if traj.ped_mask[e, m]:
            p = traj.ped_pos[e, : end + 1, m]
            ax.plot(p[:, 0], p[:, 1], color="gray", lw=0.9, alpha=0.8)
            ax.add_patch(
                mpatches.Circle(p[-1], traj.ped_radius[e, m], fc=_PED_MAP, ec="dimgray", lw=1)
            )
    every = max(1, round(disc_every / dt))
    lc = None
    for n in range(traj.num_agents):
        col = COLORS[n % len(COLORS)]
        k = int(np.clip(traj.steps[e, n], 0, traj.pos.shape[1] - 1))
        p = traj.pos[e, : k + 1, n]
        r = float(traj.radius[e, n])
        if astar is not None and (e, n) in astar:
            a = np.asarray(astar[(e, n)])
            ax.plot(a[:, 0], a[:, 1], ls="--", color=col, lw=1.2, alpha=0.9)
        # faint footprints every `disc_every` seconds show speed and the disc's size
        for q in p[::every]:
            ax.add_patch(mpatches.Circle(q, r, fc=col, ec=col, alpha=0.12, lw=0.6))
        if len(p) > 1:
            seg = np.stack([p[:-1], p[1:]], axis=1)
            lc = LineCollection(seg, cmap=_TIME_CMAP, norm=norm, lw=2.2, capstyle="round")
            lc.set_array((np.arange(len(seg)) + 0.5) * dt)
            ax.add_collection(lc)
        ax.add_patch(mpatches.Circle(p[-1], r, fill=False, ec=col, lw=1.2))
        s, g = traj.start[e, n], traj.goal[e, n]
        ax.plot(*s, "o", color=col, ms=7, mec="black", mew=0.8)
        if goal_tolerance is not None:
            ax.add_patch(mpatches.Circle(g, goal_tolerance, fill=False, ec=col, ls=":", lw=1))
        ax.plot(*g, "*", color=col, ms=13, mec="black", mew=0.8)
        if traj.collision_kind[e, n] > 0:
            ax.plot(*p[-1], "X", color="red", ms=12, mec="black", mew=0.8)
    return lc


def plot_reachable(
    traj: Trajectories,
    e: int,
    sets: list,
    steps: list[int],
    path: str | Path,
    title: str = "",
    zoom: float | None = None,
) -> Path:
    """Panels of episode ``e`` at each of ``steps``: the cells any controller could occupy
    then (``sets`` from :func:`jaxnav.eval.feasibility.reachable_arrival`, its robot 0),
    the pedestrians there and where the recorded robot was (a cross once it collided).
    ``zoom``: show only that many m round the start."""
    import matplotlib.patches as mpatches

    plt = _pyplot()
    (origin, h), reach = sets[0], sets[1:]
    fig, axes = plt.subplots(
        1, len(steps), figsize=(4.2 * len(steps), 4.6), squeeze=False, layout="constrained"
    )
    col, r = COLORS[0], float(traj.radius[e, 0])
    for ax, k in zip(axes[0], steps):
        _draw_world(ax, traj.world, e)
        cells = reach[min(k, len(reach) - 1)]
        ny, nx = cells.shape
        extent = (origin[0], origin[0] + nx * h, origin[1], origin[1] + ny * h)
        ax.imshow(
            np.where(cells, 1.0, np.nan), origin="lower", extent=extent, cmap="Blues",
            vmin=0.0, vmax=1.6, alpha=0.8, interpolation="nearest",
        )  # fmt: skip
        for m in range(traj.ped_pos.shape[2]):
            if traj.ped_mask[e, m]:
                q = traj.ped_pos[e, k, m]
                ax.add_patch(
                    mpatches.Circle(q, traj.ped_radius[e, m], fc=_PED_MAP, ec="dimgray", lw=1)
                )
        stop = int(traj.steps[e, 0])
        p = traj.pos[e, min(k, stop), 0]
        ax.add_patch(mpatches.Circle(p, r, fill=False, ec=col, lw=1.5))
        if k >= stop and traj.collision_kind[e, 0] > 0:
            ax.plot(*p, "X", color="red", ms=11, mec="black", mew=0.8)
        ax.plot(*traj.start[e, 0], "o", color=col, ms=7, mec="black", mew=0.8)
        ax.plot(*traj.goal[e, 0], "*", color=col, ms=13, mec="black", mew=0.8)
        ax.set_title(f"t = {k * traj.dt:.1f} s", fontsize=11)
        if zoom is not None:
            ax.set_xlim(traj.start[e, 0, 0] - zoom, traj.start[e, 0, 0] + zoom)
            ax.set_ylim(traj.start[e, 0, 1] - zoom, traj.start[e, 0, 1] + zoom)
    handles = [
        mpatches.Patch(color=plt.get_cmap("Blues")(0.6), label="reachable by any controller"),
        mpatches.Patch(fc=_PED_MAP, ec="dimgray", label="pedestrian"),
        mpatches.Patch(fill=False, ec=col, label="the recorded robot"),
    ]
    return _finish(fig, plt, Path(path), handles, 3, title)


def plot_trajectories(
    traj: Trajectories,
    path: str | Path,
    episodes: list[int] | None = None,
    title: str = "",
    astar_paths: Mapping[tuple[int, int], np.ndarray] | None = None,
    max_panels: int = 12,
    goal_tolerance: float | None = None,
    disc_every: float = 1.0,
) -> Path:
    """Grid of episode maps: each agent's path coloured by time, its disc every
    ``disc_every`` s (faint), start (circle), goal (star; dotted circle of
    ``goal_tolerance`` m when given), collision point (red X), pedestrians (grey paths,
    gold discs at the end), the A* path dashed when given; one shared "time (s)" colorbar.

    Args:
        traj: the suite's recorded episodes (E episodes, N agents).
        path: PNG to write.
        episodes: episode indices to draw; None picks up to ``max_panels // 2`` successes
            and as many failures (spread over the suite, every failure label shown).
        title: figure title.
        astar_paths: {(episode, agent): (P, 2) waypoints in m}.
        max_panels: most panels drawn.
        goal_tolerance: goal radius (m), not part of Trajectories.
        disc_every: seconds between footprint discs.

    Returns:
        ``path`` as a Path.
    """
    import matplotlib.colors as mcolors
    from matplotlib.lines import Line2D

    plt = _pyplot()
    path = Path(path)
    labels = episode_outcomes(traj)
    eps = _pick_episodes(labels, max_panels) if episodes is None else list(episodes)
    eps = eps[:max_panels]
    if not eps:
        raise ValueError("plot_trajectories: no episodes to draw")
    ncols = min(4, math.ceil(math.sqrt(len(eps))))  # 4 -> 2 x 2, 6 -> 3 x 2, 12 -> 4 x 3
    nrows = math.ceil(len(eps) / ncols)
    b = np.asarray(traj.world["bounds"][eps], dtype=float)
    aspect = float(np.mean((b[:, 3] - b[:, 1] + 0.2) / (b[:, 2] - b[:, 0] + 0.2)))
    # inches a panel: 12 panels stay readable scaled to a GitHub page, 1-4 get more room
    w = 3.0 if ncols >= 3 else 4.5
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(w * ncols + 1.0, w * aspect * nrows + 1.2),
        squeeze=False,
        layout="constrained",
    )
    tmax = max(_episode_end(traj, e) for e in eps) * float(traj.dt)
    norm = mcolors.Normalize(0.0, tmax)
    mappable = None
    for i, ax in enumerate(axes.flat):
        if i >= len(eps):
            ax.set_axis_off()
            continue
        e = eps[i]
        lc = _draw_episode(ax, traj, e, norm, astar_paths, goal_tolerance, disc_every)
        mappable = lc if lc is not None else mappable
        label = labels[e]
        color = _OUTCOMECOLORS.get(_base_outcome(label), "black")
        ax.set_title(f"ep {e}: {label}", fontsize=12, color=color)
        ax.tick_params(labelsize=9)
        if i + ncols >= len(eps):  # bottom panel of its column
            ax.set_xlabel("x (m)", fontsize=10)
        if i % ncols == 0:
            ax.set_ylabel("y (m)", fontsize=10)
    if mappable is None:  # nothing moved: a colorbar still explains the (empty) scale
        mappable = plt.cm.ScalarMappable(norm=norm, cmap=_TIME_CMAP)
    # room between rows: a panel's title sits just under the x tick labels above it
    fig.get_layout_engine().set(hspace=0.06)
    cb = fig.colorbar(mappable, ax=axes.ravel().tolist(), shrink=0.8, pad=0.01)
    cb.set_label("time (s)", fontsize=11)
    handles = [
        Line2D([], [], marker="o", ls="", color="lightgray", mec="black", ms=7, label="start"),
        Line2D([], [], marker="*", ls="", color="lightgray", mec="black", ms=12, label="goal"),
        Line2D([], [], marker="X", ls="", color="red", mec="black", ms=10, label="collision"),
        Line2D(
            [],
            [],
            color="gray",
            lw=0.9,
            marker="o",
            ms=8,
            mfc=_PED_MAP,
            mec="dimgray",
            markevery=[-1],
            label="pedestrian (end)",
        ),
    ]
    if astar_paths:
        handles.append(Line2D([], [], color="black", ls="--", lw=1.2, label="A* path"))
    handles += [
        Line2D([], [], marker="o", ls="", color=COLORS[n % len(COLORS)], ms=8, label=f"robot {n}")
        for n in range(min(traj.num_agents, len(COLORS)))
    ]
    # wrap the legend to the figure's width
    ncols = max(2, min(len(handles), int(fig.get_figwidth() / 1.7)))
    return _finish(fig, plt, path, handles, ncols, title)


# ----------------------------------------------------------------------------- GIF


def save_gif(
    traj: Trajectories,
    e: int,
    path: str | Path,
    fps: int = 10,
    stride: int = 1,
    title: str = "",
) -> Path:
    """Animated GIF of episode ``e``: robots as discs with a white heading tick and a
    trail, pedestrians (gold), goals (stars), the world, a red X where a robot collided
    (from that frame on), time in the title. One frame per ``stride`` steps from the
    start to when the last robot finished (the final frame always included).

    Returns:
        ``path`` as a Path.
    """
    import matplotlib.patches as mpatches
    from matplotlib.animation import FuncAnimation, PillowWriter

    plt = _pyplot()
    path = Path(path)
    end = _episode_end(traj, e)
    frames = list(range(0, end + 1, max(1, stride)))
    if frames[-1] != end:
        frames.append(end)
    dt = float(traj.dt)
    b = np.asarray(traj.world["bounds"][e], dtype=float)
    aspect = (b[3] - b[1] + 0.2) / (b[2] - b[0] + 0.2)
    # the figure follows the arena's shape (no blank bands), room for title and labels
    fig, ax = plt.subplots(figsize=(5.0, 4.4 * aspect + 0.9), layout="constrained")
    _draw_world(ax, traj.world, e)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    # artists made once and moved each frame (faster than redrawing the axes)
    peds = []
    for m in range(traj.ped_pos.shape[2]):
        if traj.ped_mask[e, m]:
            c = mpatches.Circle(traj.ped_pos[e, 0, m], traj.ped_radius[e, m], fc=_PED, ec="gray")
            ax.add_patch(c)
            peds.append((m, c))
    robots = []
    for n in range(traj.num_agents):
        col = COLORS[n % len(COLORS)]
        g = traj.goal[e, n]
        ax.plot(*g, "*", color=col, ms=13, mec="black", mew=0.8)
        (trail,) = ax.plot([], [], color=col, lw=1.2, alpha=0.7)
        disc = mpatches.Circle(traj.pos[e, 0, n], traj.radius[e, n], color=col, alpha=0.85)
        ax.add_patch(disc)
        (tick,) = ax.plot([], [], color="white", lw=1.5)
        (cross,) = ax.plot([], [], "X", color="red", ms=12, mec="black", mew=0.8)
        robots.append((n, trail, disc, tick, cross))
    head = f"{title}: " if title else ""
    ttl = ax.set_title("")

    def update(t: int) -> None:
        for m, c in peds:
            c.set_center(traj.ped_pos[e, t, m])
        for n, trail, disc, tick, cross in robots:
            p = traj.pos[e, t, n]
            trail.set_data(traj.pos[e, : t + 1, n, 0], traj.pos[e, : t + 1, n, 1])
            disc.set_center(p)
            th, r = float(traj.theta[e, t, n]), float(traj.radius[e, n])
            tick.set_data([p[0], p[0] + r * np.cos(th)], [p[1], p[1] + r * np.sin(th)])
            hit = traj.collision_kind[e, n] > 0 and t >= traj.steps[e, n]
            cross.set_data([p[0]], [p[1]]) if hit else cross.set_data([], [])
        ttl.set_text(f"{head}episode {e}, t = {t * dt:.1f} s")

    anim = FuncAnimation(fig, update, frames=frames)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------- embedding


def pca_2d(x: np.ndarray, standardize: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Project (P, D) rows onto their first two principal components (NumPy SVD).

    Centres each feature; with ``standardize`` also divides by its standard deviation
    (constant features left as is) so features with large units (ranges in m) do not
    dominate. Returns the (P, 2) coordinates and the (2,) explained variance ratios
    (zeros pad a missing second component when D < 2 or P < 2).
    """
    x = np.asarray(x, dtype=np.float64)
    x = x - x.mean(axis=0)
    if standardize:
        sd = x.std(axis=0)
        x = x / np.where(sd > 0, sd, 1.0)
    _, s, vt = np.linalg.svd(x, full_matrices=False)
    z = np.zeros((x.shape[0], 2))
    k = min(2, vt.shape[0])
    z[:, :k] = x @ vt[:k].T
    var = s**2
    ratio = np.zeros(2)
    ratio[:k] = var[:k] / var.sum() if var.sum() > 0 else 0.0
    return z, ratio


def _tsne(x: np.ndarray, seed: int) -> np.ndarray:
    try:
        from sklearn.manifold import TSNE
    except ImportError as err:
        raise ImportError('method="tsne" needs scikit-learn: pip install "jaxnav[eval]"') from err
    x = np.asarray(x, dtype=np.float64)
    sd = x.std(axis=0)
    x = (x - x.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    perplexity = float(min(30.0, max(2.0, (len(x) - 1) / 3)))
    return TSNE(n_components=2, init="pca", perplexity=perplexity, random_state=seed).fit_transform(
        x
    )


def plot_embedding(
    obs: np.ndarray,
    outcome: np.ndarray | Sequence[str] | Sequence[int],
    time_to_impact: np.ndarray,
    path: str | Path,
    method: str = "pca",
    title: str = "",
    max_points: int = 5000,
    seed: int = 0,
    standardize: bool = True,
) -> Path:
    """2-D embedding of visited observations, two panels: points coloured by their
    episode's outcome, and by time to impact (s; only points of collision episodes
    coloured, the others grey).

    Args:
        obs: (P, D) observations.
        outcome: (P,) outcome of each point's episode: strings ("success",
            "collision (wall)", "timeout"; the part before " (" picks the colour) or ints
            indexing :data:`OUTCOMES`.
        time_to_impact: (P,) seconds until the episode's collision, NaN where none.
        path: PNG to write.
        method: "pca" (NumPy SVD) or "tsne" (scikit-learn, ``pip install "jaxnav[eval]"``).
        max_points: at most this many points, a seeded random subsample.
        seed: subsample (and t-SNE) seed.
        standardize: PCA on standardized features.

    Returns:
        ``path`` as a Path.
    """
    plt = _pyplot()
    path = Path(path)
    obs = np.asarray(obs, dtype=np.float64)
    labels = np.asarray([_base_outcome(o) for o in np.asarray(outcome).tolist()], dtype=object)
    tti = np.asarray(time_to_impact, dtype=np.float64)
    if obs.ndim != 2 or not (len(obs) == len(labels) == len(tti)):
        raise ValueError(
            f"plot_embedding: obs {obs.shape}, outcome {labels.shape}, time_to_impact "
            f"{tti.shape}: want (P, D), (P,), (P,)"
        )
    if method not in ("pca", "tsne"):
        raise ValueError(f"plot_embedding: method {method!r}, want 'pca' or 'tsne'")
    keep = np.flatnonzero(np.all(np.isfinite(obs), axis=1))  # inf ranges break the SVD
    rng = np.random.default_rng(seed)
    if len(keep) > max_points:
        keep = np.sort(rng.choice(keep, max_points, replace=False))
    obs, labels, tti = obs[keep], labels[keep], tti[keep]
    if len(obs) == 0:
        raise ValueError("plot_embedding: no finite observations")
    if method == "pca":
        z, ratio = pca_2d(obs, standardize)
        axis = [f"PC{i + 1} ({100 * ratio[i]:.0f} % var.)" for i in range(2)]
    else:
        z = _tsne(obs, seed)
        axis = ["t-SNE 1", "t-SNE 2"]
    # draw in random order so no class paints over another wholesale
    order = rng.permutation(len(z))
    z, labels, tti = z[order], labels[order], tti[order]
    size = 10 if len(z) > 1000 else 18

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5.2), layout="constrained")
    names = [o for o in OUTCOMES if o in set(labels)] + sorted(set(labels) - set(OUTCOMES))
    for i, name in enumerate(names):
        sel = labels == name
        col = _OUTCOMECOLORS.get(name, COLORS[(i + 4) % len(COLORS)])
        ax0.scatter(*z[sel].T, s=size, color=col, alpha=0.6, lw=0, label=f"{name} ({sel.sum()})")
    ax0.legend(title="episode outcome (points)", fontsize=10, markerscale=2)
    ax0.set_title("by episode outcome", fontsize=12)

    has = np.isfinite(tti)
    ax1.scatter(*z[~has].T, s=size, color="lightgray", alpha=0.5, lw=0, label="no impact")
    if has.any():
        # short time to impact dark: the states right before a crash stand out on grey
        sc = ax1.scatter(*z[has].T, s=size, c=tti[has], cmap="magma", alpha=0.8, lw=0)
        fig.colorbar(sc, ax=ax1).set_label("time to impact (s)", fontsize=11)
    ax1.legend(fontsize=10, markerscale=2, loc="best")
    ax1.set_title("by time to impact (collision episodes)", fontsize=12)
    for ax in (ax0, ax1):
        ax.set_xlabel(axis[0], fontsize=11)
        ax.set_ylabel(axis[1], fontsize=11)
    fig.suptitle(title or f"observations ({method.upper()}, {len(z)} points)", fontsize=13)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------- comparison


def _family(row: Mapping[str, Any]) -> str:
    """A row's suite family: its "family" key, else the suite name before the first "/"."""
    return str(row.get("family") or str(row["suite"]).split("/")[0])


def _stat(row: Mapping[str, Any], key: str) -> tuple[float, float, float]:
    """(mean, lower error, upper error) of ``row[key]``, NaN where missing."""
    v = row.get(key)
    if v is None:
        return math.nan, 0.0, 0.0
    if not isinstance(v, Mapping):
        return float(v), 0.0, 0.0
    m = v.get("mean")
    m = math.nan if m is None else float(m)
    lo, hi = v.get("ci_low"), v.get("ci_high")
    lo = m if lo is None or not np.isfinite(lo) else float(lo)
    hi = m if hi is None or not np.isfinite(hi) else float(hi)
    return m, max(0.0, m - lo), max(0.0, hi - m)


def _bars(
    ax: Any, x: np.ndarray, stats: list[tuple[float, float, float]], width: float, **kw: Any
) -> None:
    """Bars of (mean, lower error, upper error) at ``x``; "n/a" where the mean is NaN, so
    a missing metric reads as missing rather than as zero."""
    m, lo, hi = (np.array(v, dtype=float) for v in zip(*stats))
    ax.bar(x, m, width, yerr=[lo, hi], capsize=2, error_kw={"lw": 1}, **kw)
    for xi in x[~np.isfinite(m)]:
        ax.text(xi, 0, "n/a", ha="center", va="bottom", fontsize=10, color="dimgray")


def plot_comparison(rows: list[dict], path: str | Path, title: str = "") -> Path:
    """Controllers side by side, one figure row per suite family: success (solid) and
    collision (hatched) rates with CI error bars, and extra time (s) with its CI; suites
    on the x axis, one colour per controller.

    Args:
        rows: {"controller": str, "suite": str, "success": {"mean", "ci_low",
            "ci_high"}, "collision": {...}, "extra_time": {...}}; optional "family" (else
            the suite name before the first "/"). Missing metrics leave a gap.
        path: PNG to write.
        title: figure title.

    Returns:
        ``path`` as a Path.
    """
    from matplotlib.patches import Patch

    plt = _pyplot()
    path = Path(path)
    if not rows:
        raise ValueError("plot_comparison: no rows")
    controllers = list(dict.fromkeys(str(r["controller"]) for r in rows))
    families = list(dict.fromkeys(_family(r) for r in rows))
    n_suites = max(len({r["suite"] for r in rows if _family(r) == f}) for f in families)
    width = max(11.0, 1.2 * n_suites * max(1, len(controllers)) * 0.9 + 4)
    fig, axes = plt.subplots(
        len(families),
        2,
        figsize=(min(width, 18.0), 3.8 * len(families) + 0.8),
        squeeze=False,
        layout="constrained",
        gridspec_kw={"width_ratios": [1.6, 1.0]},
    )
    colors = {c: COLORS[i % len(COLORS)] for i, c in enumerate(controllers)}
    nc = len(controllers)
    for fi, fam in enumerate(families):
        ax_rate, ax_time = axes[fi]
        fam_rows = [r for r in rows if _family(r) == fam]
        suites = list(dict.fromkeys(str(r["suite"]) for r in fam_rows))
        x = np.arange(len(suites))
        look = {(str(r["controller"]), str(r["suite"])): r for r in fam_rows}
        # rates: per suite, 2 * nc bars (success, collision per controller) in 0.8 width
        bw = 0.8 / (2 * nc)
        bw_t = 0.8 / nc
        for ci, c in enumerate(controllers):
            for mi, (key, hatch) in enumerate((("success", None), ("collision", "///"))):
                stats = [_stat(look.get((c, s), {}), key) for s in suites]
                _bars(
                    ax_rate,
                    x - 0.4 + bw * (mi * nc + ci + 0.5),
                    stats,
                    bw,
                    color=colors[c] if hatch is None else "white",
                    edgecolor=colors[c],
                    hatch=hatch,
                    lw=1.2,
                )
            stats = [_stat(look.get((c, s), {}), "extra_time") for s in suites]
            _bars(ax_time, x - 0.4 + bw_t * (ci + 0.5), stats, bw_t, color=colors[c])
        short = [s.split("/", 1)[1] if s.startswith(f"{fam}/") else s for s in suites]
        rot = 20 if max(len(s) for s in short) * len(short) > 40 else 0
        for ax in (ax_rate, ax_time):
            ax.set_xticks(x, short, rotation=rot, ha="right" if rot else "center", fontsize=10)
            ax.grid(axis="y", alpha=0.3)
            ax.set_axisbelow(True)
            ax.set_xlim(-0.6, len(suites) - 0.4)
        ax_rate.set_ylim(0, 1.05)
        ax_rate.set_ylabel("rate (0-1)", fontsize=11)
        ax_rate.set_title(f"{fam}: success and collision rate", fontsize=12)
        ax_time.set_ylabel("extra time (s)", fontsize=11)
        ax_time.set_title(f"{fam}: extra time", fontsize=12)
    handles = [Patch(color=colors[c], label=c) for c in controllers] + [
        Patch(fc="gray", ec="gray", label="success"),
        Patch(fc="white", ec="gray", hatch="///", label="collision"),
    ]
    return _finish(fig, plt, path, handles, min(len(handles), 8), title)


# ----------------------------------------------------------------------------- tables


def _cell(v: Any, digits: int) -> str:
    """ "mean [lo, hi]" of a {"mean","ci_low","ci_high"} dict, or the plain number."""
    if v is None:
        return "–"
    if isinstance(v, Mapping):
        m = v.get("mean")
        if m is None or not np.isfinite(m):
            return "–"
        lo, hi = v.get("ci_low"), v.get("ci_high")
        s = f"{m:.{digits}f}"
        if lo is not None and hi is not None and np.isfinite(lo) and np.isfinite(hi):
            s += f" [{lo:.{digits}f}, {hi:.{digits}f}]"
        return s
    if isinstance(v, (int, float, np.number)) and not isinstance(v, bool):
        return f"{v:.{digits}f}" if np.isfinite(v) else "–"
    return str(v)


def _finish(fig, plt, path: Path, handles: list, ncols: int, title: str) -> Path:
    """Legend below the axes, title, save, close."""
    fig.legend(handles=handles, loc="outside lower center", ncols=ncols, fontsize=10, frameon=False)
    if title:
        fig.suptitle(title, fontsize=13)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def markdown_table(
    rows: Sequence[Mapping[str, Any]],
    columns: Sequence[str],
    units: Mapping[str, str] | None = None,
    index: Sequence[str] = ("suite",),
    digits: int | Mapping[str, int] = 3,
) -> str:
    """GitHub markdown table, one line per row: the ``index`` columns (left aligned, as
    text) then each metric of ``columns`` (right aligned) as "mean [lo, hi]" (e.g.
    "0.982 [0.973, 0.988]"), or the number alone without a CI, "–" where missing.

    Args:
        rows: dicts holding the index keys and, per metric, {"mean", "ci_low",
            "ci_high"} or a number.
        columns: metric keys, in order.
        units: {metric: unit}; the header reads "metric (unit)" (no unit: "metric").
        index: leading text columns (e.g. ("controller", "suite")).
        digits: decimals, one for all or {metric: decimals} (3 where not named).

    Returns:
        The table, lines joined by "\\n", with a trailing newline.
    """
    units = units or {}

    def nd(c: str) -> int:
        return digits.get(c, 3) if isinstance(digits, Mapping) else digits

    head = list(index) + [f"{c} ({units[c]})" if units.get(c) else c for c in columns]
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join([" --- "] * len(index) + [" ---: "] * len(columns)) + "|",
    ]
    for r in rows:
        cells = [str(r.get(k, "")) for k in index] + [_cell(r.get(c), nd(c)) for c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
