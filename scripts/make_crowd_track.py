"""Write the crowd track the ``replay`` suite replays (``jaxnav/eval/data/crowd.csv``).

    python scripts/make_crowd_track.py [out.csv]

6 pedestrians walk across an 8 x 8 m square between random points near opposite
edges (0.4-0.9 m/s preferred speed), avoiding each other with a social-force model
(Helbing & Molnar 1995: goal attraction with relaxation time 0.5 s, exponential
repulsion A = 2 m/s^2, B = 0.3 m between discs of radius 0.25 m), for 120 s; positions
are written every 0.4 s (the 2.5 Hz of the ETH/UCY annotations) as ``t, id, x, y``.
It is a synthetic stand-in for a recorded crowd (no dataset ships with jaxnav); pass
your own recording with ``suite=replay:PATH.csv``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SIDE, N, RADIUS, DT, SECONDS, EVERY = 8.0, 6, 0.25, 0.1, 120.0, 4


def _edge_point(rng: np.random.Generator, side: int) -> np.ndarray:
    u = rng.uniform(0.8, SIDE - 0.8)
    return np.array([(0.5, u), (SIDE - 0.5, u), (u, 0.5), (u, SIDE - 0.5)][side])


def simulate(seed: int = 0) -> list[tuple[float, int, float, float]]:
    rng = np.random.default_rng(seed)
    sides = rng.integers(0, 4, N)
    pos = np.stack([_edge_point(rng, s) for s in sides])
    goal = np.stack([_edge_point(rng, s ^ 1) for s in sides])  # the opposite edge
    speed = rng.uniform(0.4, 0.9, N)
    vel = np.zeros((N, 2))
    rows = []
    for k in range(int(SECONDS / DT) + 1):
        if k % EVERY == 0:
            rows += [
                (round(k * DT, 2), i, round(p[0], 3), round(p[1], 3)) for i, p in enumerate(pos)
            ]
        d = goal - pos
        dist = np.linalg.norm(d, axis=1, keepdims=True)
        arrived = dist[:, 0] < 0.4
        for i in np.flatnonzero(arrived):  # turn back towards a point on the far edge
            sides[i] ^= 1
            goal[i] = _edge_point(rng, sides[i] ^ 1)
        want = speed[:, None] * d / np.maximum(dist, 1e-9)
        force = (want - vel) / 0.5
        rel = pos[:, None] - pos[None]
        r = np.linalg.norm(rel, axis=-1) + np.eye(N) * 1e9
        push = 2.0 * np.exp((2 * RADIUS - r) / 0.3)[..., None] * rel / r[..., None]
        force += push.sum(axis=1)
        vel = vel + DT * force
        v = np.linalg.norm(vel, axis=1, keepdims=True)
        vel *= np.minimum(1.0, 1.3 * speed[:, None] / np.maximum(v, 1e-9))
        pos = np.clip(pos + DT * vel, RADIUS, SIDE - RADIUS)
    return rows


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else Path(__file__).parents[1] / "jaxnav/eval/data/crowd.csv"
    rows = simulate()
    out.write_text("t,id,x,y\n" + "".join(f"{t},{i},{x},{y}\n" for t, i, x, y in rows))
    print(f"wrote {out}: {N} pedestrians, {SECONDS:g} s, {len(rows)} rows")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
