"""Shortest collision-free path lengths on the static map: the reference that
``path_ratio_astar`` and ``spl`` compare a robot's path with.

The map is rasterized to a grid of signed clearances whose obstacles are inflated by the
robot radius (configuration space: the robot is a point there). A start with its goal
in line of sight is answered by the straight line; otherwise scikit-image's
:class:`skimage.graph.MCP_Geometric` (Dijkstra on the 8-connected grid, diagonal moves
cost sqrt(2) cells) finds a grid path, which is then pulled taut (any-angle): greedy
line-of-sight string pulling, then corner cutting until the polygon rests on the
obstacles it wraps around.

Why the pulling: an 8-connected path can only head in multiples of 45 degrees, so it
overestimates a straight path by up to 8.2 % (at 22.5 degrees), and greedy string
pulling alone still leaves 3-5 % around a pillar (its vertices are grid-path vertices,
which run wide of the obstacle). Lines of sight interpolate the clearance bilinearly
between cell centres, so the free region's boundary is located to a small fraction of a
cell rather than to the cell (nearest-cell occupancy made the same paths 1 % too long).

Measured (``resolution=0.05``, 4 x 4 m arena, robot radius 0.1-0.2 m):

* unobstructed (any direction): exact, the straight line;
* around a single pillar (analytic tangent-arc-tangent length, 5 start/goal pairs):
  within 0.012 % with the clearance field, the path at most 0.6 mm inside the inflated
  pillar (4 pairs; the 5th passes on the other side, see below); 0.3-0.9 % long with
  nearest-cell occupancy alone (``clearance=None``);
* random worlds (2-6 pillars, 2 inner walls, 200 agents), 5 cm against 1 cm grids:
  mean |difference| 0.05 %, 196 of 200 within 0.1 %; the other 4 (0.6-3.8 %) pass an
  obstacle on different sides. The search picks the side the 8-connected metric
  prefers, and the pulling keeps it: where two ways round differ by less than a few
  percent the path can take the longer one (0.66 % in one of the pillar cases above).

Speed (one CPU core of a busy 2-core machine): 1000 such episodes take 2.8-3.3 s with
one agent each and 9-10 s with 4 agents. Half the agents see their goal and cost a line
of sight; a searched agent costs about 1.5 ms of Dijkstra and 4-5 ms of pulling; each
episode's grid about 1 ms.

scikit-image is the optional ``[eval]`` dependency: it is imported inside the functions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from jaxnav.eval.trajectory import Trajectories

# Lines of sight are sampled at this fraction of a cell.
_LOS_STEP = 0.25
# Points checked per line-of-sight batch: bounds the (chunk, samples, 2) temporaries.
_LOS_CHUNK = 64


def _cell_centres(n: int, lo: float, resolution: float) -> np.ndarray:
    """(n,) centres (m) of ``n`` cells of size ``resolution`` starting at ``lo``."""
    return lo + (np.arange(n) + 0.5) * resolution


def _window(lo: float, hi: float, origin: float, resolution: float, n: int) -> tuple[int, int]:
    """Index range [i0, i1) of the cells whose centres may lie in [lo, hi] (m)."""
    i0 = int(np.floor((lo - origin) / resolution - 0.5))
    i1 = int(np.ceil((hi - origin) / resolution + 0.5))
    return max(i0, 0), min(i1, n)


def clearance_field(
    world: dict[str, np.ndarray],
    resolution: float = 0.05,
    inflate: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Signed clearance of every cell centre for a robot of radius ``inflate``.

    The clearance is the distance (m) from the cell centre to the nearest wall segment,
    box, pillar disc or arena bound, minus ``inflate``: negative where a robot centred
    there would collide (the simulator's rule, strict ``<``), capped at two cells (only
    its sign and its values near zero are used). Wall segments have no thickness, so
    they count as at least half a cell diagonal (``resolution / sqrt(2)``) thick: every
    cell a wall crosses is blocked and no grid move can step across a wall.

    Each obstacle is evaluated on the cells of its inflated bounding box only, with
    vectorized distances (a Python loop over obstacles, none over cells).

    Args:
        world: one episode's geometry, no episode axis: ``segments`` (S, 4) ``x0, y0,
            x1, y1``, ``segment_mask`` (S,), ``circles`` (C, 3) ``cx, cy, r``,
            ``circle_mask`` (C,), ``bounds`` (4,) ``xmin, ymin, xmax, ymax``, optional
            ``boxes`` (K, 4) ``xmin, ymin, xmax, ymax`` and ``box_mask`` (K,).
        resolution: cell size (m).
        inflate: robot radius (m).

    Returns:
        ``(field, origin)``: field (ny, nx) float (m) indexed ``[iy, ix]``, cell
        ``(iy, ix)`` centred at ``origin + (ix + 0.5, iy + 0.5) * resolution``; origin
        (2,) the arena's lower-left corner ``xmin, ymin`` (m).
    """
    xmin, ymin, xmax, ymax = (float(v) for v in np.asarray(world["bounds"]))
    nx = max(int(np.ceil((xmax - xmin) / resolution - 1e-9)), 1)
    ny = max(int(np.ceil((ymax - ymin) / resolution - 1e-9)), 1)
    xs = _cell_centres(nx, xmin, resolution)
    ys = _cell_centres(ny, ymin, resolution)
    cap = 2.0 * resolution
    margin = cap + resolution  # exact values wherever the cap does not bind

    # arena bounds: the disc must stay inside (the simulator's p - r < lo rule)
    bx = np.minimum(xs - xmin, xmax - xs)
    by = np.minimum(ys - ymin, ymax - ys)
    field = np.minimum(np.minimum(by[:, None], bx[None, :]) - inflate, cap)

    def stamp(x_lo: float, x_hi: float, y_lo: float, y_hi: float, fn: Callable) -> None:
        """field = min(field, fn(x, y)) over the cells near [x_lo, x_hi] x [y_lo, y_hi]."""
        i0, i1 = _window(x_lo - margin, x_hi + margin, xmin, resolution, nx)
        j0, j1 = _window(y_lo - margin, y_hi + margin, ymin, resolution, ny)
        if i0 < i1 and j0 < j1:
            gx, gy = np.meshgrid(xs[i0:i1], ys[j0:j1])  # (h, w) each
            np.minimum(field[j0:j1, i0:i1], fn(gx, gy), out=field[j0:j1, i0:i1])

    wall_r = max(inflate, resolution / np.sqrt(2.0))
    segs = np.asarray(world["segments"], float).reshape(-1, 4)
    seg_mask = np.asarray(world["segment_mask"], bool).reshape(-1)
    for x0, y0, x1, y1 in segs[seg_mask]:
        dx, dy = x1 - x0, y1 - y0
        den = dx * dx + dy * dy

        def seg_clear(gx, gy, x0=x0, y0=y0, dx=dx, dy=dy, den=den):
            u = ((gx - x0) * dx + (gy - y0) * dy) / den if den > 0 else np.zeros_like(gx)
            u = np.clip(u, 0.0, 1.0)
            return np.hypot(gx - x0 - u * dx, gy - y0 - u * dy) - wall_r

        lo_x, hi_x = min(x0, x1) - wall_r, max(x0, x1) + wall_r
        stamp(lo_x, hi_x, min(y0, y1) - wall_r, max(y0, y1) + wall_r, seg_clear)

    circles = np.asarray(world["circles"], float).reshape(-1, 3)
    circle_mask = np.asarray(world["circle_mask"], bool).reshape(-1)
    for cx, cy, cr in circles[circle_mask]:

        def circle_clear(gx, gy, cx=cx, cy=cy, cr=cr):
            return np.hypot(gx - cx, gy - cy) - cr - inflate

        reach = cr + inflate
        stamp(cx - reach, cx + reach, cy - reach, cy + reach, circle_clear)

    boxes = np.asarray(world.get("boxes", np.zeros((0, 4))), float).reshape(-1, 4)
    box_mask = np.asarray(world.get("box_mask", np.zeros((0,), bool)), bool).reshape(-1)
    for bx0, by0, bx1, by1 in boxes[box_mask]:

        def box_clear(gx, gy, bx0=bx0, by0=by0, bx1=bx1, by1=by1):
            # signed distance to the solid box: negative inside
            ex = np.maximum(bx0 - gx, gx - bx1)
            ey = np.maximum(by0 - gy, gy - by1)
            outside = np.hypot(np.maximum(ex, 0.0), np.maximum(ey, 0.0))
            return outside + np.minimum(np.maximum(ex, ey), 0.0) - inflate

        stamp(bx0 - inflate, bx1 + inflate, by0 - inflate, by1 + inflate, box_clear)
    return field, np.array([xmin, ymin])


def rasterize(
    world: dict[str, np.ndarray],
    resolution: float = 0.05,
    inflate: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Occupancy grid of one episode's static map, obstacles inflated by ``inflate``.

    A cell is blocked when a robot of radius ``inflate`` centred at the cell centre
    would touch a wall, box, pillar or arena bound (see :func:`clearance_field`, whose
    negative cells these are).

    Args:
        world: one episode's geometry (no episode axis), as in :func:`clearance_field`.
        resolution: cell size (m).
        inflate: robot radius (m).

    Returns:
        ``(grid, origin)``: grid (ny, nx) bool, True where blocked, indexed ``[iy, ix]``
        with cell ``(iy, ix)`` centred at ``origin + (ix + 0.5, iy + 0.5) * resolution``;
        origin (2,) ``xmin, ymin`` (m).
    """
    field, origin = clearance_field(world, resolution, inflate)
    return field < 0.0, origin


@dataclasses.dataclass
class _Map:
    """A grid searched for paths: blocked cells, and optionally the clearance field
    (then lines of sight interpolate it between cell centres)."""

    grid: np.ndarray
    origin: np.ndarray
    resolution: float
    field: np.ndarray | None = None

    def cell_of(self, p: np.ndarray) -> np.ndarray:
        """(..., 2) integer ``(iy, ix)`` cells of points (..., 2) ``x, y`` (m)."""
        f = (p - self.origin) / self.resolution
        return np.floor(f[..., ::-1]).astype(np.int64)

    def centre(self, cell: tuple[int, int]) -> np.ndarray:
        """(2,) centre (m) of cell ``(iy, ix)``."""
        return self.origin + (np.array([cell[1], cell[0]], float) + 0.5) * self.resolution

    def free_at(self, p: np.ndarray) -> np.ndarray:
        """(...,) bool: points (..., 2) are in free space (outside the grid: blocked)."""
        ny, nx = self.grid.shape
        x = (p[..., 0] - self.origin[0]) / self.resolution  # cells from the lower left
        y = (p[..., 1] - self.origin[1]) / self.resolution
        inside = (x >= 0) & (x <= nx) & (y >= 0) & (y <= ny)
        if self.field is None or nx < 2 or ny < 2:  # nearest cell centre
            ix = np.clip(x, 0, nx - 1).astype(np.int64)
            iy = np.clip(y, 0, ny - 1).astype(np.int64)
            return inside & ~self.grid[iy, ix]
        # bilinear between the 4 surrounding centres (clamped in the outer half cells):
        # a distance field is nearly linear, so its zero crossing is located to a small
        # fraction of a cell
        fx = np.clip(x - 0.5, 0.0, nx - 1 - 1e-9)
        fy = np.clip(y - 0.5, 0.0, ny - 1 - 1e-9)
        i0, j0 = fx.astype(np.int64), fy.astype(np.int64)  # floor: both are >= 0
        tx, ty = fx - i0, fy - j0
        g = self.field.ravel()
        k = j0 * nx + i0
        v = (g[k] * (1 - tx) + g[k + 1] * tx) * (1 - ty)
        v += (g[k + nx] * (1 - tx) + g[k + nx + 1] * tx) * ty
        return inside & (v >= 0.0)

    def visible_pairs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(K,) bool: each segment ``a[k]`` -> ``b[k]`` ((K, 2) each) stays free
        (sampled every ``_LOS_STEP`` cells or closer)."""
        if len(a) == 0:
            return np.zeros((0,), bool)
        d = b - a
        n = np.ceil(np.sqrt((d * d).sum(-1)) / (_LOS_STEP * self.resolution)).astype(np.int64)
        n += 1  # samples per segment, both ends included
        # all samples of all segments in one flat array: segment idx[j], fraction t[j]
        first = np.cumsum(n) - n
        idx = np.repeat(np.arange(len(a)), n)
        t = (np.arange(int(n.sum())) - first[idx]) / np.maximum(n[idx] - 1, 1)
        free = self.free_at(a[idx] + t[:, None] * d[idx])
        return np.logical_and.reduceat(free, first)

    def visible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(K,) bool: the segment from ``a`` (2,) to each of ``b`` (K, 2) stays free."""
        return self.visible_pairs(np.broadcast_to(a, b.shape), b)


def _polyline_length(path: np.ndarray) -> float:
    """Length (m) of a polyline (P, 2)."""
    return float(np.sqrt((np.diff(path, axis=0) ** 2).sum(-1)).sum())


def _dedupe(path: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """The polyline (P, 2) without consecutive repeated points (within ``eps`` m)."""
    step = np.sqrt((np.diff(path, axis=0) ** 2).sum(-1))
    return path[np.concatenate([[True], step > eps])]


def _string_pull(m: _Map, pts: np.ndarray) -> np.ndarray:
    """Shorten the free polyline ``pts`` (P, 2): from each kept vertex, jump to the last
    vertex before the first one out of sight. Returns the kept vertices (Q, 2)."""
    keep = [0]
    a = 0
    last = len(pts) - 1
    while a < last:
        nxt = last
        c0, size = a + 1, 4  # growing batches: the first blocked vertex is often close
        while c0 <= last:
            c1 = min(c0 + size, last + 1)
            vis = m.visible(pts[a], pts[c0:c1])
            if not vis.all():
                # max(): progress even where a diagonal grid move grazed a blocked corner
                nxt = max(c0 + int(np.argmin(vis)) - 1, a + 1)
                break
            c0, size = c1, min(2 * size, _LOS_CHUNK)
        keep.append(nxt)
        a = nxt
    return pts[keep]


def _string_pull_local(m: _Map, pts: np.ndarray, window: int = 4) -> np.ndarray:
    """:func:`_string_pull` looking at most ``window`` vertices ahead, with every line
    of sight checked in one batch: drops the redundant vertices corner cutting leaves."""
    p = len(pts)
    if p < 3:
        return pts
    i, k = np.meshgrid(np.arange(p - 1), np.arange(1, window + 1), indexing="ij")
    j = i + k  # (P-1, window) candidate targets
    valid = j < p
    vis = np.zeros(j.shape, bool)
    vis[valid] = m.visible_pairs(pts[i[valid]], pts[j[valid]])
    vis |= ~valid  # past the end: never the first blocked one
    keep = [0]
    a = 0
    while a < p - 1:
        row = vis[a]
        jump = int(np.argmin(row)) if not row.all() else window  # first blocked, as k - 1
        a = min(a + max(jump, 1), p - 1)
        keep.append(a)
    return pts[keep]


def _turning_points(pts: np.ndarray) -> np.ndarray:
    """The grid path (P, 2) without the interior points of its straight runs (a pulled
    path only needs the points where the grid path changes direction)."""
    if len(pts) < 3:
        return pts
    step = np.diff(pts, axis=0)
    same = np.all(np.isclose(step[1:], step[:-1]), axis=1)
    return pts[np.concatenate([[True], ~same, [True]])]


def _cut_corners(m: _Map, path: np.ndarray, min_turn: float = 0.05) -> np.ndarray:
    """One corner-cutting pass over the free polyline ``path`` (P, 2).

    Every interior vertex ``v`` (neighbours ``u``, ``w``) turning by more than
    ``min_turn`` rad is replaced by the two points at distance ``c`` from it along its
    edges, for the largest ``c`` among ``cmax * 2**-k`` (k = 0..5; ``cmax`` is half the
    shorter edge, so the cuts of neighbouring corners never overlap) whose chord is in
    sight. (Corners turning less gain under ``c * min_turn**2 / 4`` each: nothing.)
    """
    fracs = 0.5 ** np.arange(6)
    u, v, w = path[:-2], path[1:-1], path[2:]  # (V, 2) each
    du, dw = u - v, w - v
    lu = np.sqrt((du * du).sum(-1))
    lw = np.sqrt((dw * dw).sum(-1))
    c = 0.5 * np.minimum(lu, lw)[:, None] * fracs[None, :]  # (V, K) cuts (m)
    a = v[:, None] + du[:, None] * (c / lu[:, None])[..., None]  # (V, K, 2)
    b = v[:, None] + dw[:, None] * (c / lw[:, None])[..., None]
    # turn angle = pi - angle(u, v, w)
    turn = np.pi - np.arccos(np.clip((du * dw).sum(-1) / (lu * lw), -1.0, 1.0))
    todo = turn > min_turn
    vis = np.zeros(c.shape, bool)
    if todo.any():
        vis[todo] = m.visible_pairs(a[todo].reshape(-1, 2), b[todo].reshape(-1, 2)).reshape(
            -1, len(fracs)
        )
    ok = vis.any(axis=1)  # a corner with no free cut stays
    k = np.argmax(vis, axis=1)  # the largest free cut
    rows = np.arange(len(v))
    pieces = np.where(
        ok[:, None, None], np.stack([a[rows, k], b[rows, k]], axis=1), np.stack([v, v], axis=1)
    )  # (V, 2, 2)
    # cuts of half an edge from both ends meet at its midpoint: drop the duplicates
    return _dedupe(np.concatenate([path[:1], pieces.reshape(-1, 2), path[-1:]]))


def _pull_taut(m: _Map, pts: np.ndarray, max_passes: int = 24, rtol: float = 1e-4) -> np.ndarray:
    """Shorten the free grid path ``pts`` (P, 2) to a nearly taut any-angle path.

    Greedy string pulling alone keeps grid-path vertices, which lie outside the taut path
    wherever the 8-connected path runs wide of an obstacle (3-5 % too long around a
    pillar). Alternating corner cutting (the polygon slides onto the obstacles it wraps)
    with local pulling (the shortcuts that opens, and fewer vertices) gets within
    0.012 % of the tangent-arc-tangent path around a pillar in about 7 passes; it stops
    when a pass gains less than ``rtol``. It keeps the grid path's side of every
    obstacle.
    """
    path = _string_pull(m, _turning_points(_dedupe(pts)))
    length = _polyline_length(path)
    for _ in range(max_passes):
        if len(path) < 3:
            break
        new = _string_pull_local(m, _cut_corners(m, path))
        new_length = _polyline_length(new)
        if new_length > length * (1.0 - rtol):
            break
        path, length = new, new_length
    return path


def _snap(m: _Map, p: np.ndarray, snap: float) -> tuple[int, int] | None:
    """The free cell ``(iy, ix)`` containing ``p``, else the free cell whose centre is
    nearest to ``p`` within ``snap`` m, else None."""
    ny, nx = m.grid.shape
    c = m.cell_of(p)
    if 0 <= c[0] < ny and 0 <= c[1] < nx and not m.grid[c[0], c[1]]:
        return int(c[0]), int(c[1])
    k = int(np.ceil(snap / m.resolution)) + 1
    j0, j1 = max(c[0] - k, 0), min(c[0] + k + 1, ny)
    i0, i1 = max(c[1] - k, 0), min(c[1] + k + 1, nx)
    if j0 >= j1 or i0 >= i1:
        return None
    jj, ii = np.mgrid[j0:j1, i0:i1]
    d2 = (m.origin[0] + (ii + 0.5) * m.resolution - p[0]) ** 2
    d2 += (m.origin[1] + (jj + 0.5) * m.resolution - p[1]) ** 2
    d2 = np.where(m.grid[j0:j1, i0:i1] | (d2 > snap * snap), np.inf, d2)
    flat = int(np.argmin(d2))
    if not np.isfinite(d2.flat[flat]):
        return None
    return int(jj.flat[flat]), int(ii.flat[flat])


def _mcp_for(grid: np.ndarray) -> Any:
    """``MCP_Geometric`` over free cells of cost 1 (blocked cells are impassable)."""
    from skimage.graph import MCP_Geometric

    return MCP_Geometric(np.where(grid, np.inf, 1.0))


def shortest_path_length(
    grid: np.ndarray,
    origin: np.ndarray,
    resolution: float,
    start: np.ndarray,
    goal: np.ndarray,
    snap: float = 0.1,
    mcp: Any = None,
    clearance: np.ndarray | None = None,
) -> tuple[float, np.ndarray | None]:
    """Shortest free path from ``start`` to ``goal`` on an inflated occupancy grid.

    The direct line of sight is tried first (exact when free); otherwise Dijkstra on the
    8-connected grid (``MCP_Geometric``) finds a grid path, its end cells are replaced by
    the true start and goal and the path is pulled taut (see the module docstring for
    the measured accuracy). A start or goal whose cell is blocked after inflation (a
    robot starting closer than a cell to an obstacle) is joined by a straight segment to
    the nearest free cell centre within ``snap`` m; with none there, or with the goal
    unreachable, there is no path.

    Args:
        grid, origin: from :func:`rasterize`; resolution: its cell size (m).
        start, goal: (2,) positions (m).
        snap: the farthest a blocked start or goal is moved to a free cell (m).
        mcp: an ``MCP_Geometric`` already built on this grid (reused by every agent of an
            episode), or a no-argument callable returning one (called only if a search
            is needed); built here if None.
        clearance: optional :func:`clearance_field` of the same map: lines of sight then
            interpolate it (sub-cell accurate, about 1 % shorter around obstacles than
            nearest-cell occupancy at 5 cm).

    Returns:
        ``(length_m, path)``: path (P, 2) the pulled polyline from start to goal (m), or
        ``(nan, None)`` when there is no path.
    """
    m = _Map(np.asarray(grid, bool), np.asarray(origin, float), float(resolution), clearance)
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)
    s_cell, g_cell = _snap(m, start, snap), _snap(m, goal, snap)
    if s_cell is None or g_cell is None:
        return float("nan"), None
    s_snapped = tuple(m.cell_of(start)) != s_cell
    g_snapped = tuple(m.cell_of(goal)) != g_cell
    # the part pulled taut runs between the two free end points
    a = m.centre(s_cell) if s_snapped else start
    b = m.centre(g_cell) if g_snapped else goal
    if m.visible(a, b[None])[0]:
        inner = np.stack([a, b])
    else:
        if mcp is None:
            mcp = _mcp_for(m.grid)
        elif not hasattr(mcp, "find_costs"):
            mcp = mcp()  # a lazy factory: built for an episode's first search only
        cum, _ = mcp.find_costs([s_cell], [g_cell])
        if not np.isfinite(cum[g_cell]):
            return float("nan"), None
        cells = np.asarray(mcp.traceback(g_cell), float)  # (P, 2) iy, ix; start first
        pts = m.origin[None, :] + (cells[:, ::-1] + 0.5) * m.resolution
        if len(pts) < 2:  # one cell, yet no straight line inside it: keep both ends
            pts = np.stack([a, b])
        pts[0], pts[-1] = a, b
        inner = _pull_taut(m, pts)
    parts = ([start[None]] if s_snapped else []) + [inner] + ([goal[None]] if g_snapped else [])
    path = np.concatenate(parts, axis=0)
    return _polyline_length(path), path


def shortest_paths(
    traj: Trajectories,
    resolution: float = 0.05,
    return_paths: int = 0,
    snap: float = 0.1,
) -> tuple[np.ndarray, dict[tuple[int, int], np.ndarray]]:
    """Shortest static-map path length of every agent of every episode.

    One clearance grid (and at most one ``MCP_Geometric``) per episode and distinct
    robot radius, shared by its agents. Pedestrians and the other robots are ignored:
    this is the static-map reference, to the goal's centre (a robot stops within the
    goal tolerance, so its path can come out slightly shorter). Assign the lengths to
    ``traj.shortest`` for the metrics to use them.

    Args:
        traj: the recorded episodes (``world``, ``start``, ``goal``, ``radius`` read).
        resolution: grid cell size (m).
        return_paths: keep the paths of the first ``return_paths`` episodes (pictures).
        snap: see :func:`shortest_path_length` (m).

    Returns:
        ``(lengths, paths)``: lengths (E, N) m, NaN where no path exists; paths
        ``{(e, n): (P, 2) m}`` for e < return_paths and the agents that have a path.
    """
    e_count, n_count = traj.start.shape[:2]
    lengths = np.full((e_count, n_count), np.nan)
    paths: dict[tuple[int, int], np.ndarray] = {}
    for e in range(e_count):
        world = {k: np.asarray(v[e]) for k, v in traj.world.items()}
        radii = np.asarray(traj.radius[e], float)
        for r in np.unique(radii):
            field, origin = clearance_field(world, resolution, inflate=float(r))
            grid = field < 0.0
            built: list[Any] = []

            def lazy_mcp(grid: np.ndarray = grid, built: list[Any] = built) -> Any:
                # most agents of open worlds see their goal: search only when one doesn't
                if not built:
                    built.append(_mcp_for(grid))
                return built[0]

            for n in np.flatnonzero(radii == r):
                length, path = shortest_path_length(
                    grid,
                    origin,
                    resolution,
                    traj.start[e, n],
                    traj.goal[e, n],
                    snap,
                    lazy_mcp,
                    field,
                )
                lengths[e, n] = length
                if e < return_paths and path is not None:
                    paths[(e, int(n))] = path
    return lengths, paths
