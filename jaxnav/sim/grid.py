"""Occupancy-grid worlds: exact lidar by grid traversal, swept disc collisions, clearance.

A map world's grid lives once in ``EnvParams.grids`` (:class:`GridMaps`: every map of the
run, padded to one shape) and each world only names its map (``World.grid``, -1 for
none), so thousands of worlds on one building share one copy of it.

The lidar walks the cell boundaries a ray crosses in order (Amanatides-Woo DDA) and
returns the exact distance to the boundary of the first blocked cell, every cell a
closed box. The walk has a static length (:func:`ray_steps`), so it vectorizes over
beams, robots and worlds. Traversal arithmetic is in cell units relative to the map's
corner, so float32 keeps sub-millimetre precision on building-scale maps.

Long walks (fine maps, long range) skip empty space: each free cell also stores the
radius k of the largest free square of (2k + 1)^2 cells centred on it (a chessboard
distance transform, once per map) and a step leaves that whole square. A plain step is
the k = 0 case, so every step still ends on a cell boundary and a hit stays exact.
Most rays then end within a few steps; the few that graze walls finish in a loop over
a gathered fraction of the lanes (see :func:`cast_rays_grid`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxnav.sim.geometry import point_segment_distance_sq

# relative tolerance under which a ray counts as passing through a cell corner (as the
# primitives' watertight joints, so float32 rounding never slips between two cells)
_CORNER_EPS = 1e-6
# GridMaps.cells_bits: bit 0 the cell itself, then its neighbours
_PLUS_X, _MINUS_X, _PLUS_Y, _MINUS_Y = 1, 2, 3, 4
_SKIP_SHIFT = 5  # bits above: the free square's radius k (cells), -1 for a blocked cell


def neighbour_bits(blocked: np.ndarray) -> np.ndarray:
    """(..., H, W) int32 bits of a padded grid (..., H, W) bool: bit 0 the cell, bits
    1-4 its +x, -x, +y, -y neighbours (cells outside count as blocked), the bits from
    ``_SKIP_SHIFT`` up its :func:`free_square_radius`."""
    b = np.pad(blocked, [(0, 0)] * (blocked.ndim - 2) + [(1, 1), (1, 1)], constant_values=True)
    c = b[..., 1:-1, 1:-1].astype(np.int32)
    c |= b[..., 1:-1, 2:].astype(np.int32) << _PLUS_X
    c |= b[..., 1:-1, :-2].astype(np.int32) << _MINUS_X
    c |= b[..., 2:, 1:-1].astype(np.int32) << _PLUS_Y
    c |= b[..., :-2, 1:-1].astype(np.int32) << _MINUS_Y
    k = np.stack([free_square_radius(x) for x in blocked.reshape(-1, *blocked.shape[-2:])])
    return c | (k.reshape(blocked.shape) << _SKIP_SHIFT)


def free_square_radius(blocked: np.ndarray) -> np.ndarray:
    """(H, W) int32: for a free cell the radius k of the largest free square of
    (2k+1) x (2k+1) cells centred on it (cells outside count as blocked); -1 for a
    blocked cell. A ray leaves that square in one step."""
    from scipy import ndimage

    padded = np.pad(~blocked, 1, constant_values=False)
    # chessboard distance (cells) from each free cell to the nearest blocked one
    d = ndimage.distance_transform_cdt(padded, metric="chessboard")[1:-1, 1:-1]
    return np.where(blocked, -1, d - 1).astype(np.int32)


@struct.dataclass
class GridMaps:
    """The occupancy grids of a run's map worlds (G maps, padded to Hp x Wp cells).

    Attributes:
        blocked: (G, Hp, Wp) bool; index ``[g, iy + 1, ix + 1]`` is cell (ix, iy) of map
            g, with a blocked border of one cell all round (and blocked padding), so a ray
            or a disc never leaves the array.
        cells_bits: (G, Hp, Wp) int32, the same cells as bits: 1 blocked, and whether the
            neighbour at +x, -x, +y, -y is blocked (the lidar's corner test), and above
            ``_SKIP_SHIFT`` the radius of the free square centred on the cell.
        clear: (G, Hp, Wp) float32 m, :func:`cell_clearance`: where a disc fits, in one
            gather (starts, goals, pedestrians).
        origin: (G, 2) world position (m) of cell (0, 0)'s lower-left corner.
        resolution: (G,) m per cell.
        cells: (G, L, 2) int32 cell indices (ix, iy) where a robot may start or end
            (free for the largest robot disc plus clearance, in the map's largest such
            connected region, so every goal is reachable from every start), padded.
        num_cells: (G,) int32 valid entries of ``cells``.
        size: (G, 2) float32 map extent (m), width and height.
        window: static; cells per side of the patch a robot's swept disc can touch in
            one step (collisions).
        clear_window: static; cells per side of the patch searched for the nearest
            blocked cell (placement, pedestrians, clearance).
    """

    blocked: jax.Array
    cells_bits: jax.Array
    clear: jax.Array
    origin: jax.Array
    resolution: jax.Array
    cells: jax.Array
    num_cells: jax.Array
    size: jax.Array
    window: int = struct.field(pytree_node=False, default=4)
    clear_window: int = struct.field(pytree_node=False, default=4)


def cell_clearance(blocked: np.ndarray, resolution: float) -> np.ndarray:
    """(H, W) float32 m: a lower bound on the distance from any point of each cell to the
    nearest blocked cell (or the map's edge); 0 for blocked cells. The Euclidean
    transform between cell centres less a cell diagonal: half of it from the nearest
    blocked centre to that cell's box, half from this cell's centre to its corners."""
    from scipy import ndimage

    padded = np.pad(blocked, 1, constant_values=True)
    d = ndimage.distance_transform_edt(~padded)[1:-1, 1:-1] - math.sqrt(2.0)
    return (np.maximum(d, 0.0) * resolution).astype(np.float32)


def placement_cells(blocked: np.ndarray, resolution: float, margin: float) -> np.ndarray:
    """(L, 2) int32 cells (ix, iy) of the largest 4-connected region of cells every point
    of which is at least ``margin`` (m) from every blocked cell (:func:`cell_clearance`):
    anywhere in them a disc of radius ``margin`` fits, and each reaches every other."""
    from scipy import ndimage

    ok = cell_clearance(blocked, resolution) >= margin - 1e-6
    labels, count = ndimage.label(ok)
    if count == 0:
        return np.zeros((0, 2), np.int32)
    sizes = np.bincount(labels.ravel())[1:]
    iy, ix = np.nonzero(labels == 1 + int(np.argmax(sizes)))
    return np.stack([ix, iy], -1).astype(np.int32)


def cells_to_boxes(blocked: np.ndarray, resolution: float, origin=(0.0, 0.0)) -> np.ndarray:
    """(K, 4) solid boxes ``xmin, ymin, xmax, ymax`` (m) covering exactly the blocked
    cells (H, W) (row 0 the lowest y): each row's runs of blocked cells, merged with the
    same run in the rows above. Greedy, not minimal; the brute-force form of a map (the
    benchmarks' comparison, and baselines that want primitives)."""
    blocked = np.asarray(blocked, bool)
    boxes, open_runs = [], {}  # (x0, x1) -> y0 of a run still growing upwards
    for y in range(blocked.shape[0] + 1):
        row = blocked[y] if y < blocked.shape[0] else np.zeros(blocked.shape[1], bool)
        edges = np.diff(np.concatenate([[0], row.astype(np.int8), [0]]))
        runs = set(zip(np.nonzero(edges == 1)[0].tolist(), np.nonzero(edges == -1)[0].tolist()))
        for run in list(open_runs):
            if run not in runs:
                boxes.append((run[0], open_runs.pop(run), run[1], y))
        for run in runs:
            open_runs.setdefault(run, y)
    b = np.asarray(boxes, np.float64).reshape(-1, 4) * resolution
    return (b + np.tile(np.asarray(origin, np.float64)[:2], 2)).astype(np.float32)


def build_grids(
    blocked: Sequence[np.ndarray],
    resolution: Sequence[float],
    origin: Sequence[Sequence[float]],
    margin: float,
    reach: float,
    clear: float = 0.0,
) -> GridMaps:
    """:class:`GridMaps` of several maps.

    Args:
        blocked: per map, (H, W) bool, row 0 the lowest y.
        resolution: per map, m per cell.
        origin: per map, (x, y) of cell (0, 0)'s lower-left corner (m).
        margin: m a start or goal keeps from blocked cells (largest radius + clearance).
        reach: m, the largest distance from a robot's centre at the start of a step to a
            point its disc covers during the step (radius + step length); sizes
            :attr:`GridMaps.window`.
        clear: m, the distance up to which :func:`grid_nearest` is exact (at least the
            margin); sizes :attr:`GridMaps.clear_window`.
    """
    hp = max(b.shape[0] for b in blocked) + 2
    wp = max(b.shape[1] for b in blocked) + 2
    grids, clear_lb, cells = [], [], []
    for b, res in zip(blocked, resolution):
        b = np.asarray(b, bool)
        full = np.ones((hp, wp), bool)
        full[1 : b.shape[0] + 1, 1 : b.shape[1] + 1] = b
        grids.append(full)
        c = np.zeros((hp, wp), np.float32)
        c[1 : b.shape[0] + 1, 1 : b.shape[1] + 1] = cell_clearance(b, float(res))
        clear_lb.append(c)
        cells.append(placement_cells(b, float(res), margin))
    most = max(1, max(len(c) for c in cells))
    padded = np.zeros((len(cells), most, 2), np.int32)
    for i, c in enumerate(cells):
        padded[i, : len(c)] = c
    finest = min(resolution)
    return GridMaps(
        blocked=jnp.asarray(np.stack(grids)),
        cells_bits=jnp.asarray(neighbour_bits(np.stack(grids))),
        clear=jnp.asarray(np.stack(clear_lb)),
        origin=jnp.asarray(np.asarray(origin, np.float32)[:, :2]),
        resolution=jnp.asarray(np.asarray(resolution, np.float32)),
        cells=jnp.asarray(padded),
        num_cells=jnp.asarray([len(c) for c in cells], jnp.int32),
        size=jnp.asarray(
            [[b.shape[1] * r, b.shape[0] * r] for b, r in zip(blocked, resolution)], jnp.float32
        ),
        window=2 * math.ceil(reach / finest) + 2,
        clear_window=2 * math.ceil(max(clear, margin) / finest) + 4,
    )


def map_cells(grids: GridMaps, g: int) -> np.ndarray:
    """(H, W) bool, map ``g``'s own blocked cells on the host (border and padding cut)."""
    res = float(grids.resolution[g])
    w, h = (np.asarray(grids.size[g]) / res).round().astype(int)
    return np.asarray(grids.blocked[g])[1 : h + 1, 1 : w + 1]


def _lookup(grids: GridMaps, g: jax.Array, ix: jax.Array, iy: jax.Array) -> jax.Array:
    """Whether cells (ix, iy) of map g (any shape) are blocked; outside the map: True."""
    _, hp, wp = grids.blocked.shape
    inside = (ix >= -1) & (ix < wp - 1) & (iy >= -1) & (iy < hp - 1)
    flat = grids.blocked.reshape(-1)
    idx = (g * hp + jnp.clip(iy + 1, 0, hp - 1)) * wp + jnp.clip(ix + 1, 0, wp - 1)
    return jnp.where(inside, flat[idx], True)


def ray_steps(max_range: float, resolution: float) -> int:
    """Cell boundaries a ray of ``max_range`` (m) can cross on a grid of ``resolution``
    (m): at most ``range * (|cos| + |sin|) / res`` plus one per axis, and
    ``|cos| + |sin| <= sqrt(2)``."""
    return math.floor(math.sqrt(2.0) * max_range / resolution + 1e-6) + 2


# above this many boundaries per ray the lidar skips empty space (on CPU a skipping step
# costs about 3.5x a plain one, so short walks stay plain: benchmarks/map_worlds.py)
SKIP_ABOVE = 32
FIRST_STEPS = 16  # skipping steps every ray takes before the unfinished ones are gathered


def cast_rays_grid(
    grids: GridMaps,
    g: jax.Array,
    origin: jax.Array,
    dx: jax.Array,
    dy: jax.Array,
    max_range: jax.Array | float,
    bound: int,
    steps: int | None = None,
    leftover: int | None = None,
) -> jax.Array:
    """Distance along rays from ``origin`` (2,) in unit directions (dx, dy) (R,) to the
    first blocked cell of map ``g``; ``max_range`` (m) where none is nearer; 0 from
    inside a blocked cell. (R,) float32, exact.

    ``bound`` (static): :func:`ray_steps` of the largest range and finest resolution.
    Up to :data:`SKIP_ABOVE` every ray walks ``bound`` boundaries (plain DDA). Beyond,
    each step leaves the free square around the cell (the cell's radius k; a plain step
    is k = 0). Most rays end within a few such steps and a few graze walls for tens, so
    every ray takes ``steps`` (default :data:`FIRST_STEPS`) of them, then the first R / 3
    still going are gathered for 16 more, then the first R / 12 still going until they
    end (``leftover``: one stage of that many until they end instead), and any others
    in a loop over all rays that runs only when some ray needs it. The stages hold the
    worst robot of 1024 on a 20 m building at 5 cm and 6 m range, clean or SLAM-like,
    with room to spare (benchmarks/map_worlds.py).
    """
    res = grids.resolution[g]
    o = (jnp.asarray(origin, jnp.float32) - grids.origin[g]) / res  # cell units
    tiny = jnp.float32(1e-30)
    inv_x = 1.0 / jnp.where(jnp.abs(dx) < tiny, tiny, dx)
    inv_y = 1.0 / jnp.where(jnp.abs(dy) < tiny, tiny, dy)
    _, hp, wp = grids.cells_bits.shape
    flat = grids.cells_bits.reshape(-1)
    ix = jnp.clip(jnp.floor(o[0]).astype(jnp.int32), -1, wp - 2)
    iy = jnp.clip(jnp.floor(o[1]).astype(jnp.int32), -1, hp - 2)
    right, up = dx >= 0, dy >= 0
    limit = jnp.asarray(max_range, jnp.float32) / res
    # per ray: |d| (cells of x per unit t), the parameter between successive x (y)
    # boundaries, the flat-index steps, the neighbour bits ahead and behind
    rays = dict(
        ax=jnp.abs(dx),
        ay=jnp.abs(dy),
        d_x=jnp.abs(inv_x),
        d_y=jnp.abs(inv_y),
        step_x=jnp.where(right, 1, -1),
        step_y=jnp.where(up, wp, -wp),
        ahead_x=jnp.where(right, _PLUS_X, _MINUS_X),
        ahead_y=jnp.where(up, _PLUS_Y, _MINUS_Y),
        back_x=jnp.where(right, _MINUS_X, _PLUS_X),
        back_y=jnp.where(up, _MINUS_Y, _PLUS_Y),
    )
    idx = jnp.broadcast_to(g * (hp * wp) + (iy + 1) * wp + ix + 1, dx.shape)
    bits = flat[idx]
    state = (
        jnp.where((bits & 1) == 1, 0.0, jnp.inf),  # the hit (cells), inf while going
        idx,
        bits,
        # the ray parameter (cells) at the current cell's next x and y boundaries
        ((ix + right).astype(jnp.float32) - o[0]) * inv_x,
        ((iy + up).astype(jnp.float32) - o[1]) * inv_y,
    )

    def plain(state, r):
        t, idx, bits, t_x, t_y = state
        across_x = t_x <= t_y
        t_next = jnp.minimum(t_x, t_y)
        # through a cell corner (t_x == t_y) the ray also touches the cell beside the one
        # it enters: a closed blocked box there is hit at the corner. It is a neighbour
        # of the current cell, so its bit is at hand and a step costs one gather.
        tie = jnp.abs(t_x - t_y) <= _CORNER_EPS * jnp.maximum(t_next, 1.0)
        beside = (bits >> jnp.where(across_x, r["ahead_y"], r["ahead_x"])) & 1
        idx = idx + jnp.where(across_x, r["step_x"], r["step_y"])
        t_x = jnp.where(across_x, t_x + r["d_x"], t_x)
        t_y = jnp.where(across_x, t_y, t_y + r["d_y"])
        bits = flat[idx]
        hit = ((bits & 1) == 1) | (tie & (beside == 1)) | (t_next >= limit)
        # the first hit is the smallest: boundaries come in increasing t, and a ray that
        # has hit may walk on (the gather clamps its index) without changing it
        return jnp.minimum(t, jnp.where(hit, t_next, jnp.inf)), idx, bits, t_x, t_y

    def skip(state, r):
        t, idx, bits, t_x, t_y = state
        # leave the free square of radius k around the cell: its far x side is k
        # boundaries beyond the next one
        k = jnp.maximum(bits >> _SKIP_SHIFT, 0).astype(jnp.float32)
        exit_x, exit_y = t_x + k * r["d_x"], t_y + k * r["d_y"]
        across_x = exit_x <= exit_y
        t_exit = jnp.minimum(exit_x, exit_y)
        # boundaries crossed on each axis up to t_exit: the exit side's k + 1 exactly (by
        # construction, not by rounding), the other side's counted
        n_x = jnp.clip(jnp.floor((t_exit - t_x) * r["ax"]) + 1.0, 0.0, k + 1.0)
        n_y = jnp.clip(jnp.floor((t_exit - t_y) * r["ay"]) + 1.0, 0.0, k + 1.0)
        n_x = jnp.where(across_x, k + 1.0, n_x)
        n_y = jnp.where(across_x, n_y, k + 1.0)
        idx = idx + n_x.astype(jnp.int32) * r["step_x"] + n_y.astype(jnp.int32) * r["step_y"]
        t_x = t_x + n_x * r["d_x"]
        t_y = t_y + n_y * r["d_y"]
        bits = flat[idx]
        # through a cell corner (both axes crossed at t_exit) the ray also touches the two
        # cells beside the one entered, its neighbours behind it (in its bits)
        eps = _CORNER_EPS * jnp.maximum(t_exit, 1.0)
        corner = (jnp.abs(t_x - r["d_x"] - t_exit) <= eps) & (
            jnp.abs(t_y - r["d_y"] - t_exit) <= eps
        )
        beside = ((bits >> r["back_x"]) | (bits >> r["back_y"])) & 1
        hit = ((bits & 1) == 1) | (corner & (beside == 1)) | (t_exit >= limit)
        return jnp.minimum(t, jnp.where(hit, t_exit, jnp.inf)), idx, bits, t_x, t_y

    if bound <= SKIP_ABOVE:
        # partly unrolled: long unrolled chains fuse badly on CPU (measured)
        state = jax.lax.fori_loop(
            0, bound, lambda _, s: plain(s, rays), state, unroll=min(bound, 8)
        )
    else:
        n = dx.shape[-1]
        steps = min(FIRST_STEPS if steps is None else steps, bound)
        if leftover is None:  # most rays end within a few steps: ever fewer lanes
            stages = ((max(1, n // 3), 16), (max(1, n // 12), None))
        else:
            stages = ((leftover, None),)
        state = jax.lax.fori_loop(0, steps, lambda _, s: skip(s, rays), state, unroll=4)
        state = _finish(state, rays, skip, bound, stages)
    return jnp.minimum(state[0] * res, jnp.asarray(max_range, jnp.float32)).astype(jnp.float32)


def _finish(state, rays, step, most: int, stages):
    """Step the rays still going (``state[0]`` inf) until they end (each at most ``most``
    more steps): per stage ``(lanes, steps)``, the first ``lanes`` of them gathered and
    stepped ``steps`` times (``None``: until they end), then any others in a loop over
    all rays that runs only when some ray needs it (see :func:`cast_rays_grid`)."""

    def until_done(state, rays, going):
        def cond(c):
            return (c[0] < most) & jnp.any(going & jnp.isinf(c[1][0]))

        def body(c):
            return c[0] + 1, step(c[1], rays)

        return jax.lax.while_loop(cond, body, (jnp.int32(0), state))[1]

    n = state[0].shape[-1]
    for lanes, steps in stages:
        if not 0 < lanes < n:
            continue
        (pick,) = jnp.nonzero(jnp.isinf(state[0]), size=lanes, fill_value=n)
        take = lambda x, pick=pick: x[jnp.minimum(pick, n - 1)]  # noqa: E731
        sub, sub_rays = jax.tree_util.tree_map(take, (state, rays))
        if steps is None:
            sub = until_done(sub, sub_rays, pick < n)
        else:
            sub = jax.lax.fori_loop(0, steps, lambda _, s, r=sub_rays: step(s, r), sub, unroll=4)
        put = lambda x, y, pick=pick: x.at[pick].set(y, mode="drop")  # noqa: E731
        state = jax.tree_util.tree_map(put, state, sub)
    return until_done(state, rays, jnp.ones(state[0].shape, bool))


def _scan_window(grids: GridMaps, g: jax.Array, lo: jax.Array, w: int, fn, init):
    """Fold ``fn(carry, corner (..., w, 2), blocked (..., w)) -> carry`` over the w rows of
    the w x w cells from the cell holding ``lo`` (..., 2) (cell units; corners are the
    cells' lower-left corners). A scan over rows keeps each row's work in cache, several
    times faster on CPU than materializing the whole window per point."""
    base = jnp.floor(lo).astype(jnp.int32)
    cx = base[..., 0:1] + jnp.arange(w, dtype=jnp.int32)  # (..., w)

    def row(carry, dy):
        cy = jnp.broadcast_to(base[..., 1:2] + dy, cx.shape)
        corner = jnp.stack([cx, cy], -1).astype(jnp.float32)
        return fn(carry, corner, _lookup(grids, g, cx, cy)), None

    return jax.lax.scan(row, init, jnp.arange(w, dtype=jnp.int32))[0]


def grid_clearance(grids: GridMaps, g: jax.Array, points: jax.Array) -> jax.Array:
    """(...) m, a lower bound on the distance from points (..., 2) to the blocked cells of
    map g (:func:`cell_clearance` of the cell each lies in; 0 off the map)."""
    _, hp, wp = grids.clear.shape
    c = jnp.floor((points - grids.origin[g]) / grids.resolution[g]).astype(jnp.int32)
    inside = (c[..., 0] >= 0) & (c[..., 0] < wp - 2) & (c[..., 1] >= 0) & (c[..., 1] < hp - 2)
    idx = (g * hp + jnp.clip(c[..., 1] + 1, 0, hp - 1)) * wp + jnp.clip(c[..., 0] + 1, 0, wp - 1)
    return jnp.where(inside, grids.clear.reshape(-1)[idx], 0.0)


def grid_nearest(grids: GridMaps, g: jax.Array, points: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Distance (m) from points (..., 2) to the nearest blocked cell of map g, and the
    nearest point of it (..., 2) (m).

    Exact up to ``clear_window / 2 - 1`` cells (at least the placement margin and
    :data:`jaxnav.scenarios.map_world.CLEARANCE_EXACT`); a point farther than that from
    every blocked cell reads that distance (a lower bound), and its nearest point is
    1e6 m away (no contact).
    """
    res = grids.resolution[g]
    p = (points - grids.origin[g]) / res
    half = grids.clear_window // 2

    def nearer(carry, corner, blocked):
        best, near = carry
        q = jnp.clip(p[..., None, :], corner, corner + 1.0)  # closest point of each box
        d2 = jnp.where(blocked, jnp.sum((p[..., None, :] - q) ** 2, -1), jnp.inf)
        j = jnp.argmin(d2, axis=-1)
        row_best = jnp.take_along_axis(d2, j[..., None], -1)[..., 0]
        row_near = jnp.take_along_axis(q, j[..., None, None], -2)[..., 0, :]
        better = row_best < best
        return jnp.where(better, row_best, best), jnp.where(better[..., None], row_near, near)

    init = (jnp.full(p.shape[:-1], jnp.inf), p)
    best, near = _scan_window(grids, g, p - half, grids.clear_window, nearer, init)
    found = best <= (half - 1.0) ** 2
    dist = jnp.sqrt(jnp.minimum(best, (half - 1.0) ** 2)) * res
    return dist, jnp.where(found[..., None], near * res + grids.origin[g], points + 1e6)


def grid_swept_hit(
    grids: GridMaps, g: jax.Array, p0: jax.Array, p1: jax.Array, radius: jax.Array
) -> jax.Array:
    """(N,) True where a disc of ``radius`` (N,) swept from p0 to p1 (N, 2) touches a
    blocked cell of map g (the chord's distance to the cell's box below the radius)."""
    res = grids.resolution[g]
    a = (p0 - grids.origin[g]) / res
    b = (p1 - grids.origin[g]) / res
    r2 = ((radius / res) ** 2)[:, None]

    def touch(hit, corner, blocked):  # corner (N, w, 2)
        d2 = segment_box_distance_sq(a[:, None], b[:, None], corner, corner + 1.0)
        return hit | jnp.any(blocked & (d2 < r2), axis=-1)

    lo = jnp.minimum(a, b) - (radius / res)[:, None]
    return _scan_window(grids, g, lo, grids.window, touch, jnp.zeros(a.shape[:1], bool))


def segment_box_distance_sq(a: jax.Array, b: jax.Array, lo: jax.Array, hi: jax.Array) -> jax.Array:
    """Squared distance between segments a-b and solid axis-aligned boxes [lo, hi]
    (all (..., 2)); 0 where they meet. Between a segment and a convex polygon that do
    not meet, the distance is attained at an endpoint or at a box corner."""
    # slab test of the segment (parameter s in [0, 1]) against the box
    d = b - a
    tiny = jnp.float32(1e-30)
    inv = 1.0 / jnp.where(jnp.abs(d) < tiny, tiny, d)
    t0, t1 = (lo - a) * inv, (hi - a) * inv
    enter = jnp.max(jnp.minimum(t0, t1), -1)
    leave = jnp.min(jnp.maximum(t0, t1), -1)
    meets = (enter <= leave) & (leave >= 0) & (enter <= 1)
    ends = jnp.minimum(
        jnp.sum((a - jnp.clip(a, lo, hi)) ** 2, -1), jnp.sum((b - jnp.clip(b, lo, hi)) ** 2, -1)
    )
    corners = [
        lo,
        hi,
        jnp.stack([lo[..., 0], hi[..., 1]], -1),
        jnp.stack([hi[..., 0], lo[..., 1]], -1),
    ]
    for c in corners:
        ends = jnp.minimum(ends, point_segment_distance_sq(c, a, b))
    return jnp.where(meets, 0.0, ends)


__all__ = [
    "GridMaps",
    "build_grids",
    "cast_rays_grid",
    "cell_clearance",
    "cells_to_boxes",
    "grid_clearance",
    "grid_nearest",
    "grid_swept_hit",
    "map_cells",
    "neighbour_bits",
    "placement_cells",
    "ray_steps",
    "segment_box_distance_sq",
]
