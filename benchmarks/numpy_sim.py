"""The same simulator step written with plain NumPy (what one writes without JAX).

Vectorized over worlds, agents, beams and primitives with broadcasting (a loop-free,
reasonably strong NumPy baseline, float32 like the JAX version): differential-drive arc
integration with acceleration limits, swept collisions against walls, pillars, other
robots and the arena bounds, lidar against segments and circles (other robots
included), and the observation. ``check_against_jax`` verifies that it reproduces the
JAX simulator's ranges and positions on the same worlds and actions.
"""

from __future__ import annotations

import numpy as np


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def raycast(origin, angles, segs, seg_mask, circles, circ_mask, max_range):
    """origin (W, N, 2), angles (W, N, B), segs (W, S, 4), circles (W, C', 3) -> (W, N, B)."""
    d = np.stack([np.cos(angles), np.sin(angles)], -1)[:, :, :, None, :]  # W N B 1 2
    o = origin[:, :, None, None, :]
    a = segs[:, None, None, :, 0:2] - o  # W N 1 S 2
    e = segs[:, None, None, :, 2:4] - segs[:, None, None, :, 0:2]
    denom = _cross(d, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(a, e) / denom
        u = _cross(a, d) / denom
    hit = (denom != 0) & (t >= 0) & (u >= -1e-5) & (u <= 1 + 1e-5) & seg_mask[:, None, None, :]
    best = np.where(hit, t, np.inf).min(-1)
    c = circles[:, None, None, :, 0:2] - o  # W N 1 C 2
    r = circles[:, None, None, :, 2]
    b = np.sum(c * d, -1)
    perp = c - b[..., None] * d
    h2 = r * r - np.sum(perp * perp, -1)
    t_near = b - np.sqrt(np.maximum(h2, 0))
    inside = np.sum(c * c, -1) <= r * r
    tc = np.where(inside, 0.0, np.where((h2 >= 0) & (t_near >= 0), t_near, np.inf))
    tc = np.where(circ_mask[:, None, None, :], tc, np.inf)
    return np.minimum(np.minimum(best, tc.min(-1)), max_range).astype(np.float32)


def _point_seg(p, a, b):
    ab = b - a
    den = np.sum(ab * ab, -1)
    t = np.clip(np.sum((p - a) * ab, -1) / np.where(den > 0, den, 1), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


class NumpySim:
    """Bare single-world-batch simulator state held in NumPy arrays (diff drive)."""

    def __init__(self, state, params, offsets):
        g = lambda x: np.array(x, np.float32)
        w = state.world
        self.segs, self.seg_mask = g(w.segments), np.array(w.segment_mask)
        if w.boxes.shape[-2] > 0:  # solid boxes as their 4 edges (exact from outside)
            from jaxnav.sim.geometry import box_edges

            k = w.boxes.shape[-2]
            edges = g(box_edges(w.boxes)).reshape(*w.boxes.shape[:-2], 4 * k, 4)
            self.segs = np.concatenate([self.segs, edges], -2)
            self.seg_mask = np.concatenate([self.seg_mask, np.repeat(w.box_mask, 4, -1)], -1)
        self.circ, self.circ_mask = g(w.circles), np.array(w.circle_mask)
        self.bounds = g(w.bounds)
        a = state.agents
        self.pos, self.theta, self.vel = g(a.pos), g(a.theta), g(a.vel)
        self.radius, self.max_v, self.goal = g(a.radius), g(a.max_v), g(a.goal)
        self.done = np.array(a.done)
        r, lidar = params.robot, params.lidar
        self.p = {
            "dt": float(params.dt),
            "min_v": float(r.min_v),
            "max_w": float(r.max_w),
            "max_acc_v": float(r.max_acc_v),
            "max_acc_w": float(r.max_acc_w),
            "lidar_max_range": float(lidar.max_range),
            "lidar_min_range": float(lidar.min_range),
            "goal_tolerance": float(params.goal_tolerance),
        }
        self.offsets = np.asarray(offsets, np.float32)

    def scan(self):
        wn = self.pos.shape[:2]
        n = wn[1]
        agents = np.concatenate([self.pos, self.radius[..., None]], -1)  # W N 3
        circles = np.concatenate(
            [np.repeat(self.circ[:, None], n, 1), np.repeat(agents[:, None], n, 1)], 2
        )  # W N C+N 3
        mask = np.concatenate(
            [
                np.repeat(self.circ_mask[:, None], n, 1),
                np.broadcast_to(~np.eye(n, dtype=bool), (wn[0], n, n)),
            ],
            2,
        )
        angles = self.theta[..., None] + self.offsets
        # per-agent circle sets: fold the agent axis into the circle axis of raycast
        out = np.empty((*wn, self.offsets.shape[0]), np.float32)
        for i in range(n):
            out[:, i : i + 1] = raycast(
                self.pos[:, i : i + 1],
                angles[:, i : i + 1],
                self.segs,
                self.seg_mask,
                circles[:, i],
                mask[:, i],
                self.p["lidar_max_range"],
            )
        return out

    def step(self, action):
        p, active = self.p, ~self.done
        a = np.clip(action, -1, 1) * active[..., None]
        v_cmd = p["min_v"] + 0.5 * (a[..., 0] + 1) * (self.max_v - p["min_v"])
        w_cmd = a[..., 1] * p["max_w"]
        dt = p["dt"]
        v = self.vel[..., 0] + np.clip(
            v_cmd - self.vel[..., 0], -p["max_acc_v"] * dt, p["max_acc_v"] * dt
        )
        w = self.vel[..., 1] + np.clip(
            w_cmd - self.vel[..., 1], -p["max_acc_w"] * dt, p["max_acc_w"] * dt
        )
        v, w = v * active, w * active
        half = 0.5 * w * dt
        chord = v * dt * np.sinc(half / np.pi)
        mid = self.theta + half
        p1 = self.pos + chord[..., None] * np.stack([np.cos(mid), np.sin(mid)], -1)
        th1 = self.theta + w * dt
        r = self.radius[..., None]
        # swept collisions
        s0, s1 = self.segs[:, None, :, 0:2], self.segs[:, None, :, 2:4]
        q0, q1 = self.pos[:, :, None], p1[:, :, None]
        dseg = np.minimum.reduce(
            [
                _point_seg(q0, s0, s1),
                _point_seg(q1, s0, s1),
                _point_seg(s0, q0, q1),
                _point_seg(s1, q0, q1),
            ]
        )
        da, db = q1 - q0, s1 - s0
        den = _cross(da, db)
        diff = s0 - q0
        with np.errstate(divide="ignore", invalid="ignore"):
            tt, uu = _cross(diff, db) / den, _cross(diff, da) / den
        crossing = (den != 0) & (tt >= 0) & (tt <= 1) & (uu >= 0) & (uu <= 1)
        dseg = np.where(crossing, 0.0, dseg)
        wall = ((dseg < r) & self.seg_mask[:, None]).any(-1)
        dc = _point_seg(self.circ[:, None, :, 0:2], q0, q1)
        pillar = ((dc < r + self.circ[:, None, :, 2]) & self.circ_mask[:, None]).any(-1)
        d0 = self.pos[:, :, None] - self.pos[:, None]
        d1 = p1[:, :, None] - p1[:, None]
        dd = _point_seg(np.zeros_like(d0), d0, d1)
        n = self.pos.shape[1]
        agent = ((dd < r + self.radius[:, None]) & ~np.eye(n, dtype=bool)).any(-1)
        lo, hi = self.bounds[:, None, 0:2], self.bounds[:, None, 2:4]
        out = ((p1 - r < lo) | (p1 + r > hi)).any(-1)
        collided = active & (wall | pillar | agent | out)
        reached = active & ~collided & (_point_seg(self.goal, self.pos, p1) <= p["goal_tolerance"])
        self.pos = np.where(collided[..., None], self.pos, p1)
        self.theta = np.where(collided, self.theta, th1)
        fin = collided | reached
        self.vel = np.stack([v, w], -1) * ~fin[..., None]
        self.done = self.done | fin
        ranges = self.scan()
        lidar = np.clip(ranges, p["lidar_min_range"], p["lidar_max_range"]) / p["lidar_max_range"]
        rel = self.goal - self.pos
        c, s = np.cos(self.theta), np.sin(self.theta)
        gx, gy = c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]
        bearing = np.arctan2(gy, gx)
        obs = np.concatenate(
            [
                lidar,
                np.stack([np.hypot(gx, gy), np.cos(bearing), np.sin(bearing)], -1),
                self.vel / np.stack([self.max_v, np.full_like(self.max_v, p["max_w"])], -1),
                a,
                np.stack([self.radius, self.max_v], -1),
            ],
            -1,
        )
        return obs.astype(np.float32), ranges


def check_against_jax(env, params, worlds: int = 16, steps: int = 5, seed: int = 0) -> float:
    """Max |range difference| (m) between NumPy and JAX over a few steps; raises if the
    positions diverge."""
    import jax
    import jax.numpy as jnp

    from jaxnav.sim.raycast import beam_offsets

    keys = jax.random.split(jax.random.PRNGKey(seed), worlds)
    _, state = jax.vmap(env.reset, (0, None))(keys, params)
    sim = NumpySim(jax.device_get(state), params, beam_offsets(env.num_beams, params.lidar.fov))
    step = jax.jit(jax.vmap(env.step, (0, 0, 0, None)))
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(steps):
        act = rng.uniform(-1, 1, (worlds, env.num_agents, 2)).astype(np.float32)
        _, state, *_ = step(keys, state, jnp.asarray(act), params)
        _, ranges = sim.step(act)
        np.testing.assert_allclose(sim.pos, np.asarray(state.agents.pos), atol=1e-4)
        worst = max(worst, float(np.abs(ranges - np.asarray(state.scans[:, :, -1])).max()))
    return worst
