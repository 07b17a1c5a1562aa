"""Map worlds: the grid lidar against brute force over boxes, and env-steps/s on maps.

    python benchmarks/map_worlds.py                      # everything, JSON to stdout
    python benchmarks/map_worlds.py --out benchmarks/out/maps --plot

Part 1, the lidar alone: 1024 robots x 200 beams, 6 m (JaxNav's matched work), each
robot at a random free spot, on
  * the 11 x 11 m room with 36 of its 121 1-m cells filled (the ``grid`` scenario's
    room): the grid lidar against today's brute force over the 36 cells as boxes;
  * a 20 x 20 m building at 5 cm (``scripts/make_office_map.py``'s, drawn from boxes: a
    clean map), and the same building as a SLAM map looks (wall faces jagged by a cell,
    clutter specks): the grid lidar against brute force over the cells merged into
    boxes (``jaxnav.sim.grid.cells_to_boxes``);
  * the building at 10, 5 and 2.5 cm, and tiled 2 x 2 (40 x 40 m): how the cost grows.
Every comparison checks that both give the same ranges. Compile time (lower + compile)
is reported apart from the steady state (median of --repeats calls).

Part 2, env-steps/s of the training stack (episode statistics + autoreset, random
actions, ``benchmarks/throughput.py``'s loop): the room as the ``grid`` scenario (boxes)
and as a map, the building maps, and the clean building as merged boxes in a world
file; with XLA's memory account at 1024 and 4096 worlds (many worlds share one grid).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from make_office_map import boxes_map, building_boxes  # noqa: E402
from throughput import MATCHED, measure  # noqa: E402

from jaxnav.scenarios.map_file import OccupancyMap, save_map  # noqa: E402
from jaxnav.scenarios.world_file import world_to_yaml_data  # noqa: E402
from jaxnav.sim.grid import build_grids, cast_rays_grid, cells_to_boxes, ray_steps  # noqa: E402
from jaxnav.sim.raycast import cast_rays_along  # noqa: E402

BEAMS, RANGE, ROBOTS = 200, 6.0, 1024


def room_cells(seed: int = 0) -> np.ndarray:
    """(11, 11) bool: 36 of the 121 cells filled, as the grid scenario fills its room."""
    rng = np.random.default_rng(seed)
    b = np.zeros(121, bool)
    b[rng.choice(121, 36, replace=False)] = True
    return b.reshape(11, 11)


def slam_like(blocked: np.ndarray, seed: int = 0) -> np.ndarray:
    """The map as SLAM leaves it: every free cell touching a wall face blocked with
    probability 0.3 (a jagged face), and 400 isolated specks (chair legs, noise)."""
    rng = np.random.default_rng(seed)
    b = blocked.copy()
    p = np.pad(blocked, 1)
    face = (p[:-2, 1:-1] | p[2:, 1:-1] | p[1:-1, :-2] | p[1:-1, 2:]) & ~blocked
    b |= face & (rng.random(b.shape) < 0.3)
    free = np.argwhere(~b)
    specks = free[rng.choice(len(free), 400, replace=False)]
    b[specks[:, 0], specks[:, 1]] = True
    return b


def _time(fn, *args, repeats: int):
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    out = jax.block_until_ready(compiled(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t0)
    return compile_s, statistics.median(times), np.asarray(out)


def lidar_case(
    name: str, blocked: np.ndarray, res: float, repeats: int, brute: str = "merged"
) -> dict:
    """The grid lidar vs brute force over the blocked cells as boxes on one map:
    ``brute`` ``cells`` (a box per cell, as the grid scenario builds its room),
    ``merged`` (:func:`cells_to_boxes`) or ``""`` (none)."""
    rng = np.random.default_rng(1)
    h, w = blocked.shape
    grids = build_grids([blocked], [res], [(0.0, 0.0)], margin=0.3, reach=0.35)
    free = np.argwhere(~blocked)
    pick = free[rng.integers(0, len(free), ROBOTS)]
    origins = jnp.asarray((pick[:, ::-1] + rng.uniform(0.05, 0.95, (ROBOTS, 2))) * res)
    ang = jnp.linspace(-jnp.pi, jnp.pi, BEAMS, endpoint=False)
    dx, dy = jnp.cos(ang), jnp.sin(ang)
    bound = ray_steps(RANGE, res)

    def grid_fn(o):
        return jax.vmap(lambda p: cast_rays_grid(grids, 0, p, dx, dy, RANGE, bound))(o)

    c_grid, t_grid, r_grid = _time(grid_fn, origins, repeats=repeats)
    row = {
        "case": name,
        "cells": f"{w} x {h} at {res * 100:g} cm",
        "blocked_cells": int(blocked.sum()),
        "boundaries_per_ray": bound,
        "grid_compile_s": round(c_grid, 2),
        "grid_ms": round(t_grid * 1e3, 2),
        "grid_rays_per_s": ROBOTS * BEAMS / t_grid,
    }
    if brute:
        if brute == "cells":
            iy, ix = np.nonzero(blocked)
            boxes = jnp.asarray(np.stack([ix, iy, ix + 1, iy + 1], -1) * res, jnp.float32)
        else:
            boxes = jnp.asarray(cells_to_boxes(blocked, res))
        walls = jnp.asarray([[0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0]]) * res

        def brute_fn(o):
            none = jnp.zeros((0, 3))
            return jax.vmap(lambda p: cast_rays_along(p, dx, dy, walls, none, RANGE, boxes=boxes))(
                o
            )

        c_b, t_b, r_b = _time(brute_fn, origins, repeats=repeats)
        row.update(
            brute_boxes=f"{int(boxes.shape[0])} {brute}",
            brute_compile_s=round(c_b, 2),
            brute_ms=round(t_b * 1e3, 2),
            speedup=round(t_b / t_grid, 2),
            max_abs_diff_m=float(np.abs(r_grid - r_b).max()),
        )
    return row


def env_case(name: str, overrides: list[str], worlds: int, repeats: int) -> dict:
    r = measure(worlds, 1, BEAMS, "wrapped", steps=50, repeats=repeats, extra=overrides)
    return {
        "case": name,
        "worlds": worlds,
        "compile_s": r["compile_s"],
        "env_steps_per_s": round(r["env_steps_per_s"]),
        "memory_mb": None if r["memory_bytes"] is None else round(r["memory_bytes"] / 2**20, 1),
    }


def boxes_world_file(blocked: np.ndarray, res: float, path: Path) -> int:
    """A world file of the map's merged boxes (one robot, a start and goal in free
    space); returns the box count."""
    import yaml

    boxes = cells_to_boxes(blocked, res)
    h, w = blocked.shape
    data = world_to_yaml_data(
        np.zeros((0, 4)),
        np.zeros(0, bool),
        np.zeros((0, 3)),
        np.zeros(0, bool),
        np.array([w * res, h * res]),
        np.array([[2.0, 2.0]]),
        np.array([[7.0, 7.0]]),
        np.array([0.0]),
        np.array([0.3]),
        np.array([0.22]),
        boxes,
        np.ones(len(boxes), bool),
    )
    data["arena_walls"] = True
    path.write_text(yaml.safe_dump(data))
    return len(boxes)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, help="folder for results.json (and the plot)")
    ap.add_argument("--plot", action="store_true", help="cost against map size, PNG")
    ap.add_argument("--skip-env", action="store_true", help="only the lidar part")
    ap.add_argument("--skip-lidar", action="store_true", help="only the env-steps/s part")
    args = ap.parse_args()
    building = boxes_map(building_boxes(), 20.0, 20.0).blocked()
    slam = slam_like(building)
    results = {"device": jax.devices()[0].device_kind, "jax": jax.__version__, "lidar": []}
    if not args.skip_lidar:
        lidar_rows(results, building, slam, args.repeats)
    if not args.skip_env:
        results["env"] = env_rows(building, slam, args.repeats)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "results.json").write_text(json.dumps(results, indent=1))
        if args.plot and results["lidar"]:
            plot(results, args.out / "map_lidar_scaling.png")
    return 0


def lidar_rows(results: dict, building: np.ndarray, slam: np.ndarray, repeats: int) -> None:
    lid = results["lidar"]
    room = room_cells()
    lid.append(lidar_case("room 11 x 11 m, 36 cells", room, 1.0, repeats, "cells"))
    lid.append(lidar_case("building, clean", building, 0.05, repeats))
    lid.append(lidar_case("building, SLAM-like", slam, 0.05, repeats))
    # how the cost grows: resolution, then size
    scaling = []
    for res in (0.1, 0.05, 0.025):
        m = boxes_map(building_boxes(), 20.0, 20.0) if res == 0.05 else _at(res)
        scaling.append(lidar_case(f"building at {res * 100:g} cm", m.blocked(), res, 3, ""))
    tiled = np.tile(building, (2, 2))
    scaling.append(lidar_case("building tiled 2 x 2 (40 m)", tiled, 0.05, 3, ""))
    results["scaling"] = scaling
    for row in lid + scaling:
        print(json.dumps(row), flush=True)


def _at(res: float) -> OccupancyMap:
    import make_office_map

    old = make_office_map.RESOLUTION
    make_office_map.RESOLUTION = res
    try:
        return boxes_map(building_boxes(), 20.0, 20.0)
    finally:
        make_office_map.RESOLUTION = old


def env_rows(building: np.ndarray, slam: np.ndarray, repeats: int) -> list[dict]:
    rows = []
    tmp = Path(tempfile.mkdtemp(prefix="jaxnav-maps-"))
    room = tmp / "room.yaml"
    save_map(OccupancyMap(room_cells(), np.zeros((11, 11), bool), 1.0), room)
    clean = save_map(OccupancyMap(building, np.zeros_like(building), 0.05), tmp / "bldg.yaml")
    noisy = save_map(OccupancyMap(slam, np.zeros_like(slam), 0.05), tmp / "slam.yaml")
    n_boxes = boxes_world_file(building, 0.05, tmp / "bldg_boxes.yaml")
    as_map = [o for o in MATCHED if "max_boxes" not in o and "grid_fill" not in o]
    as_map = [o for o in as_map if "scenario.name" not in o and "arena" not in o]
    cases = [
        ("room as the grid scenario (36 boxes)", MATCHED),
        (
            "room as a map (1 m cells)",
            [*as_map, "env.scenario.name=map", f"env.scenario.map={room}"],
        ),
        (
            "building, clean, as a map",
            [*as_map, "env.scenario.name=map", f"env.scenario.map={clean}"],
        ),
        (
            "building, SLAM-like, as a map",
            [*as_map, "env.scenario.name=map", f"env.scenario.map={noisy}"],
        ),
        (
            f"building, clean, as {n_boxes} merged boxes (world file)",
            [
                *as_map,
                "env.scenario.name=file",
                f"env.scenario.file={tmp / 'bldg_boxes.yaml'}",
                f"env.scenario.max_boxes={n_boxes}",
            ],
        ),
    ]
    for name, overrides in cases:
        for worlds in (1024, 4096) if "building, clean, as a map" in name else (1024,):
            row = env_case(name, overrides, worlds, repeats)
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = results["scaling"]
    fig, ax = plt.subplots(figsize=(6, 3.6))

    def cells(r):
        w, h = r["cells"].split(" at ")[0].split(" x ")
        return int(w) * int(h)

    by_res = [r for r in rows if "tiled" not in r["case"]]  # 20 m, 10 / 5 / 2.5 cm
    by_size = [r for r in rows if r["case"] in ("building at 5 cm",) or "tiled" in r["case"]]
    for series, label, style in (
        (by_res, "20 m, finer cells", "o-"),
        (by_size, "5 cm, 20 m -> 40 m", "s--"),
    ):
        ax.plot([cells(r) for r in series], [r["grid_ms"] for r in series], style, label=label)
    for r in rows:
        ax.annotate(
            r["case"].replace("building ", ""),
            (cells(r), r["grid_ms"]),
            fontsize=7,
            xytext=(4, 4),
            textcoords="offset points",
        )
    room = results["lidar"][0]
    ax.axhline(room["grid_ms"], color="gray", ls="--", lw=1, label="11 x 11 m room, 1 m cells")
    ax.set_xscale("log")
    ax.set_xlabel("map cells")
    ax.set_ylabel(f"ms per scan of {ROBOTS} robots x {BEAMS} beams")
    ax.set_title(f"grid lidar, {RANGE:g} m range ({results['device']})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    raise SystemExit(main())
