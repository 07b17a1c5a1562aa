"""ORCA (van den Berg, Guy, Lin, Manocha: "Reciprocal n-body collision avoidance", 2011)
in pure JAX, as the RVO2 library computes it, plus a controller and a pedestrian model.

:func:`orca_velocities` is RVO2's ``Agent::computeNewVelocity`` for a set of discs: one
ORCA half-plane per neighbour (the ``max_neighbors`` nearest within ``neighbor_dist``,
each taking half the avoidance effort, ``0.5 * u``), the incremental 2D linear program
``linearProgram2`` (closest velocity to the preferred one, inside the speed circle) and,
when that is infeasible, ``linearProgram3`` (the velocity that least violates the agent
half-planes while keeping every obstacle half-plane hard). Every loop is bounded by the
padded number of half-planes L (``lax.fori_loop`` over lines; one ``lax.while_loop`` of
at most L + 1 passes for the two programs), so it jits and vmaps over worlds.

Obstacles:

* wall segments (and the 4 edges of each box) are RVO2 obstacles of 2 vertices each,
  with RVO2's own construction: the segment is seen from the side the agent is on, the
  velocity obstacle is bounded by the two legs and the cut-off line or cut-off discs at
  ``time_horizon_obst``, a leg pointing into the segment is replaced by the segment's
  direction ("foreign" leg), and a segment whose velocity obstacle is already behind an
  earlier (nearer) obstacle half-plane adds none. Each segment is its own obstacle: the
  corners where walls meet are not merged into polygons (RVO2 would do so for a polygon
  given as one obstacle, and its k-d tree may split segments; both only change which
  redundant half-planes are added).
* pillars are static discs with full responsibility (``u``, not ``0.5 * u``), velocity
  0 and ``time_horizon_obst``: RVO2 has no discs, this is the agent construction for a
  neighbour that does not move.

All obstacle half-planes come first and stay hard in ``linearProgram3`` (RVO2's
``numObstLines``). Float32 throughout, like RVO2 (which computes in ``float``).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxnav.sim.dynamics import speed_to_action, world_velocity
from jaxnav.sim.geometry import box_edges, norm, rotate
from jaxnav.sim.pedestrians import PedestrianPolicy
from jaxnav.sim.types import EnvParams, EnvState

EPSILON = 1e-5  # RVO2's RVO_EPSILON: (almost) parallel lines in the linear programs

Controller = Callable[[jax.Array, jax.Array, EnvState, EnvParams], jax.Array]


# -- vector helpers (the same operation order as RVO2's Vector2) -----------------------
def _dot(a: jax.Array, b: jax.Array) -> jax.Array:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _det(a: jax.Array, b: jax.Array) -> jax.Array:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _normalize(v: jax.Array) -> jax.Array:
    return v / jnp.sqrt(_dot(v, v))[..., None]


def _perp(v: jax.Array) -> jax.Array:
    """v rotated by +90 degrees: the inward normal of a half-plane of direction v."""
    return jnp.stack([-v[..., 1], v[..., 0]], -1)


def _vec(x: jax.Array, y: jax.Array) -> jax.Array:
    return jnp.stack([x, y], -1)


# -- the linear programs ------------------------------------------------------------------
# A half-plane is a point p and a unit direction d; the allowed velocities are on the left
# of d (det(d, p - x) <= 0). Line sets are (L, 2) points, (L, 2) directions, (L,) active.


def _lp1(
    points: jax.Array,
    dirs: jax.Array,
    active: jax.Array,
    i: jax.Array,
    radius: jax.Array,
    opt: jax.Array,
    direction_opt: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """RVO2 ``linearProgram1``: the best point on line ``i`` inside the speed circle and
    every earlier active line. Returns (ok (), result (2,)).

    RVO2 stops at the first earlier line that empties the interval; the interval only
    shrinks, so taking the min/max over all earlier lines at once fails exactly when it
    does and otherwise gives the same bounds. ``direction_opt`` (traced bool): maximize
    along ``opt`` (as linearProgram3 asks) instead of getting closest to it.
    """
    p, d = points[i], dirs[i]
    dot = _dot(p, d)
    disc = dot * dot + radius * radius - _dot(p, p)
    root = jnp.sqrt(jnp.maximum(disc, 0.0))
    t_left, t_right = -dot - root, -dot + root
    prior = active & (jnp.arange(points.shape[0]) < i)
    denom = _det(d[None], dirs)
    numer = _det(dirs, p[None] - points)
    parallel = jnp.abs(denom) <= EPSILON
    t = numer / jnp.where(parallel, 1.0, denom)
    bound = prior & ~parallel
    t_right = jnp.minimum(t_right, jnp.min(jnp.where(bound & (denom >= 0), t, jnp.inf)))
    t_left = jnp.maximum(t_left, jnp.max(jnp.where(bound & (denom < 0), t, -jnp.inf)))
    ok = (disc >= 0) & ~jnp.any(prior & parallel & (numer < 0)) & (t_left <= t_right)
    t_dir = jnp.where(_dot(opt, d) > 0, t_right, t_left)
    t = _dot(d, opt - p)
    t_near = jnp.where(t < t_left, t_left, jnp.where(t > t_right, t_right, t))
    return ok, p + jnp.where(direction_opt, t_dir, t_near) * d


def _lp2(
    points: jax.Array,
    dirs: jax.Array,
    active: jax.Array,
    radius: jax.Array,
    opt: jax.Array,
    direction_opt: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """RVO2 ``linearProgram2``: incremental 2D LP (Seidel-style, in line order). Returns
    the result (2,) and the index of the first line it could not satisfy (L if none);
    on failure the result is the one before that line, as in RVO2."""
    num = points.shape[0]
    too_fast = _dot(opt, opt) > radius * radius
    scaled = opt / jnp.sqrt(jnp.maximum(_dot(opt, opt), 1e-30)) * radius
    result = jnp.where(direction_opt, opt * radius, jnp.where(too_fast, scaled, opt))

    def body(i, carry):
        result, fail = carry
        violated = (fail == num) & active[i] & (_det(dirs[i], points[i] - result) > 0)
        ok, new = _lp1(points, dirs, active, i, radius, opt, direction_opt)
        result = jnp.where(violated & ok, new, result)
        fail = jnp.where(violated & ~ok, i, fail)
        return result, fail

    return jax.lax.fori_loop(0, num, body, (result, jnp.asarray(num, jnp.int32)))


def _solve(
    points: jax.Array,
    dirs: jax.Array,
    active: jax.Array,
    num_obst: int,
    radius: jax.Array,
    pref: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """RVO2's ``linearProgram2`` and, if it fails, ``linearProgram3``, as one loop that
    traces the 2D LP once (half the compile time of two copies).

    Pass -1 is linearProgram2 on the lines towards ``pref``. If it failed at line b,
    passes b..L-1 are linearProgram3: where line i is violated by more than the current
    worst violation, every earlier agent line is projected onto line i (the bisector
    of the two) and the 2D LP, in direction mode along line i's inward normal, finds the
    velocity that least violates them, the first ``num_obst`` (obstacle) lines staying
    hard. A loop with a data-dependent start: under vmap it runs only as long as some
    agent of the batch needs it. Returns the velocity (2,) and b (L if feasible).
    """
    num = points.shape[0]
    idx = jnp.arange(num)
    obst = idx < num_obst

    def body(carry):
        i, result, distance, fail0 = carry
        first = i < 0
        k = jnp.maximum(i, 0)
        p, d = points[k], dirs[k]
        determinant = _det(d[None], dirs)
        parallel = jnp.abs(determinant) <= EPSILON
        same_way = _dot(d[None], dirs) > 0
        along = _det(dirs, p[None] - points) / jnp.where(parallel, 1.0, determinant)
        proj_p = jnp.where(
            parallel[:, None], 0.5 * (p[None] + points), p[None] + along[:, None] * d
        )
        proj_d = _normalize(dirs - d[None])
        keep = ~obst & (idx < k) & active & ~(parallel & same_way)
        lines_p = jnp.where((obst | first)[:, None], points, proj_p)
        lines_d = jnp.where((obst | first)[:, None], dirs, jnp.where(keep[:, None], proj_d, 1.0))
        lines_a = jnp.where(obst | first, active, keep)
        new, fail = _lp2(
            lines_p, lines_d, lines_a, radius, jnp.where(first, pref, _perp(d)), ~first
        )
        # linearProgram3: a failure here is float error (the result is feasible by
        # construction); RVO2 then keeps the previous result
        violated = active[k] & (_det(d, p - result) > distance)
        project = ~first & violated
        result = jnp.where(first, new, jnp.where(project & (fail == num), new, result))
        distance = jnp.where(project, _det(d, p - result), distance)
        fail0 = jnp.where(first, fail, fail0)
        return jnp.where(first, fail, i + 1), result, distance, fail0

    init = (jnp.asarray(-1, jnp.int32), jnp.zeros(2, points.dtype), jnp.zeros((), points.dtype))
    init = (*init, jnp.asarray(num, jnp.int32))
    _, result, _, fail = jax.lax.while_loop(lambda c: c[0] < num, body, init)
    return result, fail


# -- half-plane construction ------------------------------------------------------------
def _disc_lines(
    pos: jax.Array,
    vel: jax.Array,
    radius: jax.Array,
    other_pos: jax.Array,
    other_vel: jax.Array,
    other_radius: jax.Array,
    share: jax.Array,
    inv_horizon: jax.Array,
    inv_dt: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """ORCA half-planes of one agent against (K,) discs (RVO2's agent case).

    ``share`` (K,) is the agent's part of the avoidance: 0.5 for a reciprocating
    neighbour, 1 for a static or non-reciprocating one. Overlapping discs use the
    cut-off disc of ``dt`` (leave the overlap within one step). Returns points, dirs (K, 2).
    """
    rel_p = other_pos - pos
    rel_v = vel - other_vel
    dist_sq = _dot(rel_p, rel_p)
    comb = radius + other_radius
    comb_sq = comb * comb
    # apart: project on the cut-off disc or on the nearer leg of the truncated cone
    w = rel_v - inv_horizon[..., None] * rel_p
    w_len_sq = _dot(w, w)
    dot1 = _dot(w, rel_p)
    on_disc = (dot1 < 0) & (dot1 * dot1 > comb_sq * w_len_sq)
    w_len = jnp.sqrt(w_len_sq)
    unit_w = w / w_len[..., None]
    dir_disc = _vec(unit_w[..., 1], -unit_w[..., 0])
    u_disc = ((comb * inv_horizon - w_len)[..., None]) * unit_w
    leg = jnp.sqrt(jnp.maximum(dist_sq - comb_sq, 0.0))
    x, y = rel_p[..., 0], rel_p[..., 1]
    left_leg = _vec(x * leg - y * comb, x * comb + y * leg) / dist_sq[..., None]
    right_leg = -_vec(x * leg + y * comb, -x * comb + y * leg) / dist_sq[..., None]
    dir_leg = jnp.where((_det(rel_p, w) > 0)[..., None], left_leg, right_leg)
    u_leg = _dot(rel_v, dir_leg)[..., None] * dir_leg - rel_v
    # overlapping: the cut-off disc of one time step
    w_x = rel_v - inv_dt * rel_p
    w_x_len = jnp.sqrt(_dot(w_x, w_x))
    unit_x = w_x / w_x_len[..., None]
    dir_x = _vec(unit_x[..., 1], -unit_x[..., 0])
    u_x = ((comb * inv_dt - w_x_len)[..., None]) * unit_x
    apart = (dist_sq > comb_sq)[..., None]
    direction = jnp.where(apart, jnp.where(on_disc[..., None], dir_disc, dir_leg), dir_x)
    u = jnp.where(apart, jnp.where(on_disc[..., None], u_disc, u_leg), u_x)
    return vel + share[..., None] * u, direction


def _segment_lines(
    pos: jax.Array,
    vel: jax.Array,
    radius: jax.Array,
    segments: jax.Array,
    valid: jax.Array,
    inv_horizon: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array, jax.Array]:
    """RVO2's obstacle half-plane for (S,) isolated segments (2-vertex obstacles, both
    vertices convex), each on its own (the "already covered" test needs the line order
    and is done by the caller).

    Returns points, dirs (S, 2), added (S,) (a half-plane exists), and the two vertex
    positions relative to the agent (S, 2) each, for the coverage test.
    """
    a, b = segments[:, :2], segments[:, 2:]
    # RVO2 only sees an obstacle edge from its right-hand side; a 2-vertex obstacle is
    # the two directed edges a->b and b->a, so orient the segment to have the agent on
    # its right (an agent exactly on the line sees neither, as in RVO2's k-d tree query)
    right_of_ab = _det(a - pos, b - a) < 0
    right_of_ba = _det(b - pos, a - b) < 0
    valid = valid & (right_of_ab | right_of_ba)
    o1 = jnp.where(right_of_ab[:, None], a, b)
    o2 = jnp.where(right_of_ab[:, None], b, a)
    rel1, rel2 = o1 - pos, o2 - pos
    edge = o2 - o1
    edge_sq = _dot(edge, edge)
    valid = valid & (edge_sq > 0)
    unit = edge / jnp.sqrt(jnp.where(edge_sq > 0, edge_sq, 1.0))[:, None]  # unitDir of o1
    dsq1, dsq2 = _dot(rel1, rel1), _dot(rel2, rel2)
    r_sq = radius * radius
    s = _dot(-rel1, edge) / jnp.where(edge_sq > 0, edge_sq, 1.0)
    off = -rel1 - s[:, None] * edge
    dsq_line = _dot(off, off)

    # already overlapping: a half-plane through the origin (stop approaching)
    hit_left = (s < 0) & (dsq1 <= r_sq)
    hit_right = ~hit_left & (s > 1) & (dsq2 <= r_sq)
    hit_edge = ~hit_left & ~hit_right & (s >= 0) & (s <= 1) & (dsq_line <= r_sq)
    hit = hit_left | hit_right | hit_edge
    hit_rel = jnp.where(hit_right[:, None], rel2, rel1)
    dir_hit = jnp.where(hit_edge[:, None], -unit, _normalize(_perp(hit_rel)))
    # the right vertex is "taken care of by the neighbouring edge" unless this holds;
    # for a lone segment seen from its right side it always does
    add_hit = ~hit_right | (_det(rel2, -unit) >= 0)

    # apart: seen obliquely, one vertex alone bounds the velocity obstacle
    oblique_left = (s < 0) & (dsq_line <= r_sq)
    oblique_right = ~oblique_left & (s > 1) & (dsq_line <= r_sq)
    same = oblique_left | oblique_right
    rel_l = jnp.where(oblique_right[:, None], rel2, rel1)  # RVO2's obstacle1 after
    rel_r = jnp.where(oblique_left[:, None], rel1, rel2)  # reassignment, and obstacle2
    u1 = jnp.where(oblique_right[:, None], -unit, unit)  # unitDir of obstacle1
    w2 = jnp.where(oblique_left[:, None], unit, -unit)  # unitDir of obstacle2
    dsq_l = _dot(rel_l, rel_l)
    dsq_r = _dot(rel_r, rel_r)
    leg_l = jnp.sqrt(jnp.maximum(dsq_l - r_sq, 0.0))
    leg_r = jnp.sqrt(jnp.maximum(dsq_r - r_sq, 0.0))
    xl, yl, xr, yr = rel_l[:, 0], rel_l[:, 1], rel_r[:, 0], rel_r[:, 1]
    left_leg = _vec(xl * leg_l - yl * radius, xl * radius + yl * leg_l) / dsq_l[:, None]
    right_leg = _vec(xr * leg_r + yr * radius, -xr * radius + yr * leg_r) / dsq_r[:, None]
    # a leg may not point into the obstacle: then the edge direction bounds instead and
    # a velocity projected on that ("foreign") leg adds no half-plane
    foreign_left = _det(left_leg, u1) >= 0
    foreign_right = _det(right_leg, w2) <= 0
    left_leg = jnp.where(foreign_left[:, None], u1, left_leg)
    right_leg = jnp.where(foreign_right[:, None], w2, right_leg)

    left_cut = inv_horizon * rel_l
    right_cut = inv_horizon * rel_r
    cut_vec = right_cut - left_cut
    rel_v = vel - left_cut
    t = jnp.where(same, 0.5, _dot(rel_v, cut_vec) / jnp.where(same, 1.0, _dot(cut_vec, cut_vec)))
    t_left = _dot(rel_v, left_leg)
    t_right = _dot(vel - right_cut, right_leg)
    r_inv = radius * inv_horizon

    on_left_disc = ((t < 0) & (t_left < 0)) | (same & (t_left < 0) & (t_right < 0))
    on_right_disc = ~on_left_disc & (t > 1) & (t_right < 0)
    on_disc = on_left_disc | on_right_disc
    centre = jnp.where(on_left_disc[:, None], left_cut, right_cut)
    unit_w = _normalize(vel - centre)
    disc_dir = _vec(unit_w[:, 1], -unit_w[:, 0])
    disc_point = centre + r_inv * unit_w

    # else the nearest of the cut-off line and the two legs
    inf = jnp.inf
    foot_c = rel_v - t[:, None] * cut_vec
    foot_l = rel_v - t_left[:, None] * left_leg
    foot_r = vel - (right_cut + t_right[:, None] * right_leg)
    d_cut = jnp.where((t < 0) | (t > 1) | same, inf, _dot(foot_c, foot_c))
    d_left = jnp.where(t_left < 0, inf, _dot(foot_l, foot_l))
    d_right = jnp.where(t_right < 0, inf, _dot(foot_r, foot_r))
    pick_cut = (d_cut <= d_left) & (d_cut <= d_right)
    pick_left = ~pick_cut & (d_left <= d_right)
    pick_right = ~pick_cut & ~pick_left
    side_dir = jnp.where(
        pick_cut[:, None], -u1, jnp.where(pick_left[:, None], left_leg, -right_leg)
    )
    side_base = jnp.where(pick_right[:, None], right_cut, left_cut)
    side_point = side_base + r_inv * _perp(side_dir)
    add_side = ~(pick_left & foreign_left) & ~(pick_right & foreign_right)

    point = jnp.where(hit[:, None], 0.0, jnp.where(on_disc[:, None], disc_point, side_point))
    direction = jnp.where(hit[:, None], dir_hit, jnp.where(on_disc[:, None], disc_dir, side_dir))
    added = valid & jnp.where(hit, add_hit, on_disc | add_side)
    return point, direction, added, rel1, rel2


def _uncovered(
    points: jax.Array,
    dirs: jax.Array,
    added: jax.Array,
    rel1: jax.Array,
    rel2: jax.Array,
    radius: jax.Array,
    inv_horizon: jax.Array,
) -> jax.Array:
    """(S,) which segment half-planes RVO2 keeps, in the (nearest first) order given: a
    segment adds none when both its vertices' cut-off discs lie behind one half-plane
    already added (its velocity obstacle is then already excluded)."""
    num = points.shape[0]
    if num == 0:
        return jnp.zeros((0,), bool)
    r_inv = inv_horizon * radius

    def behind(rel: jax.Array) -> jax.Array:  # (S_line, S_segment)
        return _det(inv_horizon * rel[None] - points[:, None], dirs[:, None]) - r_inv >= -EPSILON

    covers = behind(rel1) & behind(rel2)

    def body(k, kept):
        covered = jnp.any(kept & covers[:, k])
        return kept.at[k].set(added[k] & ~covered)

    return jax.lax.fori_loop(0, num, body, jnp.zeros((num,), bool))


def _distance_sq_to_segment(p: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array:
    """RVO2 ``distSqPointLineSegment``, (S, 2) segments a-b, p (2,) -> (S,)."""
    ab = b - a
    r = _dot(p - a, ab) / jnp.maximum(_dot(ab, ab), 1e-30)
    foot = a + r[:, None] * ab
    return jnp.where(
        r < 0, _dot(p - a, p - a), jnp.where(r > 1, _dot(p - b, p - b), _dot(p - foot, p - foot))
    )


def _solve_one(
    pos: jax.Array,
    vel: jax.Array,
    radius: jax.Array,
    pref_vel: jax.Array,
    max_speed: jax.Array,
    nbr_pos: jax.Array,
    nbr_vel: jax.Array,
    nbr_radius: jax.Array,
    nbr_share: jax.Array,
    nbr_valid: jax.Array,
    circles: jax.Array,
    circle_mask: jax.Array,
    segments: jax.Array,
    segment_mask: jax.Array,
    inv_horizon: jax.Array,
    horizon_obst: jax.Array,
    inv_dt: jax.Array,
    max_obstacles: int | None,
) -> tuple[jax.Array, jax.Array]:
    """One agent's new velocity (2,) and the index of the line where linearProgram2
    failed (L if it did not, so ``linearProgram3`` was not needed)."""
    # obstacle neighbours: within the distance the agent covers in time_horizon_obst
    reach = max_speed * horizon_obst + radius
    inv_horizon_obst = 1.0 / horizon_obst
    seg_dsq = _distance_sq_to_segment(pos, segments[:, :2], segments[:, 2:])
    near = segment_mask & (seg_dsq < reach * reach)
    order = jnp.argsort(jnp.where(near, seg_dsq, jnp.inf))  # nearest first, as RVO2
    if max_obstacles is not None:
        order = order[:max_obstacles]
    seg_p, seg_d, seg_added, rel1, rel2 = _segment_lines(
        pos, vel, radius, segments[order], near[order], inv_horizon_obst
    )
    seg_keep = _uncovered(seg_p, seg_d, seg_added, rel1, rel2, radius, inv_horizon_obst)

    c_rel = circles[:, :2] - pos
    c_gap = jnp.sqrt(_dot(c_rel, c_rel)) - circles[:, 2]
    c_near = circle_mask & (c_gap < reach)
    # pillars (static, full responsibility, time_horizon_obst) and neighbours in one go
    c = circles.shape[0]
    d_p, d_d = _disc_lines(
        pos,
        vel,
        radius,
        jnp.concatenate([circles[:, :2], nbr_pos]),
        jnp.concatenate([jnp.zeros_like(circles[:, :2]), nbr_vel]),
        jnp.concatenate([circles[:, 2], nbr_radius]),
        jnp.concatenate([jnp.ones_like(circles[:, 2]), nbr_share]),
        jnp.concatenate([jnp.full((c,), inv_horizon_obst), jnp.full(nbr_share.shape, inv_horizon)]),
        inv_dt,
    )

    points = jnp.concatenate([seg_p, d_p])
    dirs = jnp.concatenate([seg_d, d_d])
    active = jnp.concatenate([seg_keep, c_near, nbr_valid])
    # padded lines never take part; give them finite values so no NaN is ever selected
    points = jnp.where(active[:, None], points, 0.0)
    dirs = jnp.where(active[:, None], dirs, jnp.array([1.0, 0.0], dirs.dtype))
    return _solve(points, dirs, active, seg_p.shape[0] + c, max_speed, pref_vel)


def _orca(
    pos: jax.Array,
    vel: jax.Array,
    radius: jax.Array,
    pref_vel: jax.Array,
    max_speed: jax.Array,
    neighbor_mask: jax.Array,
    static_circles: jax.Array,
    static_mask: jax.Array,
    segments: jax.Array,
    segment_mask: jax.Array,
    time_horizon: float | jax.Array,
    time_horizon_obst: float | jax.Array,
    dt: float | jax.Array,
    max_neighbors: int,
    neighbor_dist: float | jax.Array,
    reciprocal: jax.Array | None,
    max_obstacles: int | None,
) -> tuple[jax.Array, jax.Array]:
    """:func:`orca_velocities` that also returns (Q,) the linearProgram2 failure line
    (the number of half-planes when linearProgram3 was not needed)."""
    f32 = jnp.float32
    pos, vel, radius = (jnp.asarray(x, f32) for x in (pos, vel, radius))
    pref_vel, max_speed = jnp.asarray(pref_vel, f32), jnp.asarray(max_speed, f32)
    q, n = neighbor_mask.shape
    if reciprocal is None:
        reciprocal = jnp.ones((n,), bool)
    # the max_neighbors nearest allowed discs strictly within neighbor_dist, nearest
    # first (RVO2's k-d tree query keeps exactly these, sorted by distance)
    rel = pos[None, :, :] - pos[:q, None, :]
    dsq = _dot(rel, rel)  # (Q, N)
    nd = jnp.asarray(neighbor_dist, f32)
    allowed = neighbor_mask & ~jnp.eye(q, n, dtype=bool) & (dsq < nd * nd)
    k = min(max_neighbors, n)
    order = jnp.argsort(jnp.where(allowed, dsq, jnp.inf), axis=1)[:, :k]  # (Q, k)
    nbr_valid = jnp.take_along_axis(allowed, order, axis=1)
    share = jnp.where(reciprocal, 0.5, 1.0).astype(f32)

    def one(p, v, r, pv, vmax, idx, ok):
        return _solve_one(
            p,
            v,
            r,
            pv,
            vmax,
            pos[idx],
            vel[idx],
            radius[idx],
            share[idx],
            ok,
            jnp.asarray(static_circles, f32).reshape(-1, 3),
            jnp.asarray(static_mask, bool).reshape(-1),
            jnp.asarray(segments, f32).reshape(-1, 4),
            jnp.asarray(segment_mask, bool).reshape(-1),
            1.0 / jnp.asarray(time_horizon, f32),
            jnp.asarray(time_horizon_obst, f32),
            1.0 / jnp.asarray(dt, f32),
            max_obstacles,
        )

    return jax.vmap(one)(pos[:q], vel[:q], radius[:q], pref_vel, max_speed, order, nbr_valid)


def orca_velocities(
    pos: jax.Array,
    vel: jax.Array,
    radius: jax.Array,
    pref_vel: jax.Array,
    max_speed: jax.Array,
    neighbor_mask: jax.Array,
    static_circles: jax.Array,
    static_mask: jax.Array,
    segments: jax.Array,
    segment_mask: jax.Array,
    time_horizon: float | jax.Array = 2.0,
    time_horizon_obst: float | jax.Array = 1.0,
    dt: float | jax.Array = 0.25,
    max_neighbors: int = 10,
    neighbor_dist: float | jax.Array = 10.0,
    reciprocal: jax.Array | None = None,
    max_obstacles: int | None = None,
) -> jax.Array:
    """New ORCA velocities of the first Q of N discs (RVO2 ``computeNewVelocity``).

    Pure and jittable; vmap it over a batch of worlds. World frame, m and m/s.

    Args:
        pos, vel: (N, 2) position and current velocity of every disc (the agents solved
            for first, then any other disc they must avoid: pedestrians, ...).
        radius: (N,) m.
        pref_vel: (Q, 2) preferred velocity of the Q agents solved for.
        max_speed: (Q,) m/s, the radius of their speed circle.
        neighbor_mask: (Q, N) bool, which discs each agent may take as neighbours
            (itself never counts). Q <= N fixes how many agents are solved for.
        static_circles: (C, 3) pillars ``cx, cy, r``; static_mask (C,) bool.
        segments: (S, 4) walls ``x0, y0, x1, y1``; segment_mask (S,) bool.
        time_horizon: s, look-ahead of the agent half-planes (RVO2 ``timeHorizon``).
        time_horizon_obst: s, look-ahead of the obstacle half-planes.
        dt: s, the time step; discs already overlapping get a half-plane that separates
            them within one step.
        max_neighbors: static, the most neighbours each agent considers (nearest first).
        neighbor_dist: m, neighbours are strictly closer (centre to centre).
        reciprocal: (N,) bool, whether each disc takes its half of the avoidance
            (default all): against a disc that does not (a pedestrian unaware of robots,
            a stopped robot) the agent takes it all (``u`` instead of ``0.5 * u``).
        max_obstacles: static cap on the segments each agent considers (the nearest);
            None keeps all, as RVO2. Only a cost knob for worlds with many edges.

    Returns:
        (Q, 2) new velocities, m/s, each within its ``max_speed``.
    """
    new, _ = _orca(
        pos,
        vel,
        radius,
        pref_vel,
        max_speed,
        neighbor_mask,
        static_circles,
        static_mask,
        segments,
        segment_mask,
        time_horizon,
        time_horizon_obst,
        dt,
        max_neighbors,
        neighbor_dist,
        reciprocal,
        max_obstacles,
    )
    return new


# -- the simulator side -------------------------------------------------------------------
def _walls(state: EnvState) -> tuple[jax.Array, jax.Array]:
    """(S + 4K, 4) wall segments and each box's 4 edges, with their (S + 4K,) mask."""
    world = state.world
    edges = box_edges(world.boxes).reshape(-1, 4)
    segs = jnp.concatenate([world.segments, edges])
    mask = jnp.concatenate([world.segment_mask, jnp.repeat(world.box_mask, 4)])
    return segs, mask


def _solve_world(state, params, pos, vel, radius, pref, speed, mask, reciprocal, settings):
    """:func:`orca_velocities` against the world's pillars, walls and box edges;
    ``settings`` = (time_horizon, time_horizon_obst, max_neighbors, neighbor_dist,
    max_obstacles)."""
    horizon, horizon_obst, max_neighbors, neighbor_dist, max_obstacles = settings
    segs, seg_mask = _walls(state)
    return orca_velocities(
        pos,
        vel,
        radius,
        pref,
        speed,
        mask,
        state.world.circles,
        state.world.circle_mask,
        segs,
        seg_mask,
        horizon,
        horizon_obst,
        params.dt,
        max_neighbors,
        neighbor_dist,
        reciprocal,
        max_obstacles,
    )


def _toward(target: jax.Array, pos: jax.Array, speed: jax.Array, dt: jax.Array) -> jax.Array:
    """(K, 2) velocity towards ``target`` at ``speed``, slowed to arrive exactly within
    the last step (RVO2 examples' preferred velocity, without overshooting)."""
    d = target - pos
    dist = norm(d)
    v = jnp.minimum(speed, dist / dt)
    return d * (v / jnp.maximum(dist, 1e-9))[:, None]


def orca_controller(
    env,
    time_horizon: float = 2.0,
    time_horizon_obst: float = 1.0,
    neighbor_dist: float = 10.0,
    max_neighbors: int = 10,
    heading_gain: float = 0.5,
    safety_margin: float = 0.02,
    pref_noise: float = 0.05,
    max_obstacles: int | None = None,
) -> Controller:
    """An ORCA controller for one world of ``env`` (a bare :class:`jaxnav.sim.NavEnv`).

    Each robot is an ORCA agent at its top speed ``agents.max_v`` heading for its goal
    (slowing to arrive within the last step). Neighbours: the other robots (reciprocal;
    finished robots are stopped discs it avoids alone), the pedestrians (it avoids them
    alone: they are not assumed to cooperate), pillars, walls and box edges.

    Two additions to plain RVO2, both the usual practice with it:

    * ``safety_margin`` (m) is added to every robot's radius when planning. ORCA's
      optimum lies on the boundary of the allowed velocities, i.e. on trajectories that
      graze each other; float rounding in the env's action -> velocity round trip then
      turns a graze into a collision (seen in crossings without it).
    * ``pref_noise``: each step the preferred velocity gets a random push of up to
      ``pref_noise * max_v`` in a random direction (drawn from ``key``), as RVO2's
      examples do: perfectly symmetric encounters (circle swaps) otherwise jam. Set 0
      for a deterministic controller.

    The chosen world velocity ``u`` becomes the env's normalized action:

    * holonomic: body-frame ``u`` (rotated by -theta) / max_v, clipped to [-1, 1].
    * diff drive: heading error ``e = wrap(angle(u) - theta)``; turn towards it with
      ``omega = clip(heading_gain * e / dt, +-max_w)`` (``heading_gain`` 1 would close
      the error in one step; less keeps the acceleration-limited turn from
      overshooting) and drive at ``v = |u| max(cos e, 0)``, the part of ``u`` along the
      heading (so the robot turns in place when ``u`` points behind it); then
      ``speed_to_action(v, min_v, max_v)`` and ``omega / max_w``. ORCA assumes holonomic
      agents, so with diff drive the guarantee is lost while turning; it never reverses.
    * discrete action sets: the table row nearest to that continuous command, as
      fractions of the limits (the table's own units); returns (N,) int32 indices.

    Returns:
        ``act(key, obs, state, params) -> action`` for one world: key a PRNG key (for
        ``pref_noise``); obs (N, D) unused (ORCA reads the true state); state the bare
        :class:`jaxnav.sim.types.EnvState`; action (N, 2) in [-1, 1], or (N,) int32
        for discrete actions.
    """
    kind, actions = env.kind, env.actions
    if kind not in ("holonomic", "diff"):
        raise ValueError(f"orca_controller: unknown dynamics kind {kind!r}")
    table = env.table

    settings = (time_horizon, time_horizon_obst, max_neighbors, neighbor_dist, max_obstacles)

    def act(key: jax.Array, obs: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
        a, peds = state.agents, state.peds
        n, m = a.pos.shape[0], peds.pos.shape[0]
        vel_w = jnp.where(a.done[:, None], 0.0, world_velocity(a.vel, a.theta, kind))
        pos = jnp.concatenate([a.pos, peds.pos])
        vel = jnp.concatenate([vel_w, peds.vel])
        radius = jnp.concatenate([a.radius, peds.radius])
        reciprocal = jnp.concatenate([~a.done, jnp.zeros((m,), bool)])
        present = jnp.concatenate([a.present, peds.mask])  # absent robots are no one
        mask = jnp.broadcast_to(present[None], (n, n + m))
        pref = _toward(a.goal, a.pos, a.max_v, params.dt)
        # RVO2's examples' symmetry breaking: a small random push on the preferred
        # velocity (perfectly symmetric swaps otherwise deadlock)
        k_ang, k_len = jax.random.split(key)
        ang = jax.random.uniform(k_ang, (n,), minval=-jnp.pi, maxval=jnp.pi)
        push = jax.random.uniform(k_len, (n,)) * pref_noise * a.max_v
        pref = pref + push[:, None] * jnp.stack([jnp.cos(ang), jnp.sin(ang)], -1)
        pref = jnp.where(a.done[:, None], 0.0, pref)
        # robots plan with a slightly inflated disc: ORCA's optimum lies on the edge of
        # the allowed set (grazing contact), which float rounding turns into collisions
        radius = radius.at[:n].add(safety_margin)
        u = _solve_world(state, params, pos, vel, radius, pref, a.max_v, mask, reciprocal, settings)
        if kind == "holonomic":
            frac = rotate(u, -a.theta) / a.max_v[:, None]
            cont = jnp.clip(frac, -1.0, 1.0)
        else:
            speed = norm(u)
            err = jnp.arctan2(u[:, 1], u[:, 0]) - a.theta
            err = jnp.arctan2(jnp.sin(err), jnp.cos(err))
            err = jnp.where(speed > 1e-6, err, 0.0)  # no direction to turn to
            max_w = params.robot.max_w
            omega = jnp.clip(heading_gain * err / params.dt, -max_w, max_w)
            v = speed * jnp.maximum(jnp.cos(err), 0.0)
            if actions == "continuous":
                a0 = speed_to_action(v, params.robot.min_v, a.max_v)
                cont = jnp.clip(jnp.stack([a0, omega / max_w], -1), -1.0, 1.0)
            else:
                frac = jnp.stack([v / a.max_v, omega / max_w], -1)
        if actions == "continuous":
            return cont
        if kind == "holonomic":
            frac = cont
        d = jnp.sum((frac[:, None, :] - table[None]) ** 2, axis=-1)
        return jnp.argmin(d, axis=-1).astype(jnp.int32)

    return act


def orca_pedestrian_policy(
    kind: str,
    time_horizon: float = 2.0,
    time_horizon_obst: float = 1.0,
    neighbor_dist: float = 10.0,
    max_neighbors: int = 10,
    max_obstacles: int | None = None,
    robot_margin: float = 0.0,
) -> PedestrianPolicy:
    """A :data:`jaxnav.sim.pedestrians.PedestrianPolicy` moving pedestrians by ORCA, for
    ``make_env(cfg, pedestrian_policy=...)`` with ``env.scenario.pedestrian_motion=policy``.

    Each pedestrian avoids the other pedestrians and the robots as ordinary reciprocal
    ORCA agents (it does not know a robot is special; a finished robot is a stopped disc
    it avoids alone), and the pillars, walls and boxes. Its preferred velocity, at its
    ``peds.speed``: towards its current waypoint ``peds.waypoints[i, peds.wp_index[i]]``
    when the loops exist (K > 0; the policy motion does not advance ``wp_index``), else
    along its current velocity.

    Args:
        kind: the robots' dynamics kind (``env.kind``: "diff" or "holonomic"), to read
            their world velocity from ``state.agents.vel``.
        robot_margin: m of personal space each pedestrian keeps from a robot's disc (the
            robot's radius is planned this much larger; ``env.scenario.pedestrian_margin``).
            ORCA's optimum grazes the other disc, so without a margin a pedestrian walks
            into a robot that merely stands still (in 93 of crowd-10's first 100 worlds).

    Returns:
        ``policy(key, state, params) -> (M, 2)`` desired world velocities, m/s (0 for
        padded pedestrians).
    """
    if kind not in ("holonomic", "diff"):
        raise ValueError(f"orca_pedestrian_policy: unknown dynamics kind {kind!r}")

    settings = (time_horizon, time_horizon_obst, max_neighbors, neighbor_dist, max_obstacles)

    def policy(key: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
        a, peds = state.agents, state.peds
        m = peds.pos.shape[0]
        vel_r = jnp.where(a.done[:, None], 0.0, world_velocity(a.vel, a.theta, kind))
        pos = jnp.concatenate([peds.pos, a.pos])
        vel = jnp.concatenate([peds.vel, vel_r])
        radius = jnp.concatenate([peds.radius, a.radius + robot_margin])
        reciprocal = jnp.concatenate([jnp.ones((m,), bool), ~a.done])
        present = jnp.concatenate([peds.mask, a.present])
        mask = peds.mask[:, None] & present[None]
        speed = jnp.where(peds.mask, peds.speed, 0.0)
        if peds.waypoints.shape[1] > 0:
            target = jnp.take_along_axis(peds.waypoints, peds.wp_index[:, None, None], axis=1)
            pref = _toward(target[:, 0], peds.pos, speed, params.dt)
        else:
            cur = norm(peds.vel)
            pref = peds.vel * (speed / jnp.maximum(cur, 1e-9))[:, None]
        u = _solve_world(state, params, pos, vel, radius, pref, speed, mask, reciprocal, settings)
        return jnp.where(peds.mask[:, None], u, 0.0)

    return policy


__all__ = ["orca_controller", "orca_pedestrian_policy", "orca_velocities"]
