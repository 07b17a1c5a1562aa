"""Occupancy-grid worlds: the grid lidar, swept collisions and clearance against float64
references that treat every blocked cell as a closed box; the map scenario."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.config import ConfigError
from jaxnav.eval.suites import get_suite
from jaxnav.scenarios.map_file import OccupancyMap, save_map
from jaxnav.scenarios.map_world import map_world
from jaxnav.sim.collision import KIND_WALL
from jaxnav.sim.grid import (
    build_grids,
    cast_rays_grid,
    grid_nearest,
    grid_swept_hit,
    ray_steps,
)

H, W, RES = 12, 16, 0.25  # one grid shape for every case: one compile per function
MAX_RANGE = 3.0
STEPS = ray_steps(MAX_RANGE, RES)  # 18: the plain walk
FINE = 0.04  # the same cells finer, 1.2 m range: 44 boundaries, the skipping walk


def _cell_boxes(blocked: np.ndarray, res: float, origin) -> np.ndarray:
    iy, ix = np.nonzero(blocked)
    lo = np.stack([ix, iy], -1) * res + np.asarray(origin)
    return np.concatenate([lo, lo + res], -1).astype(np.float64)


def ref_ranges(boxes, origin, angles, max_range):
    """Float64 slab test of each ray against each closed box (the map's outside counts
    as blocked through its border of cells)."""
    d = np.stack([np.cos(angles), np.sin(angles)], -1)[:, None]  # (R, 1, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (boxes[None, :, :2] - origin) / d
        t1 = (boxes[None, :, 2:] - origin) / d
    # a ray parallel to a slab: inside it (whole line) or never
    inside = (origin >= boxes[None, :, :2]) & (origin <= boxes[None, :, 2:])
    t0 = np.where(d == 0, np.where(inside, -np.inf, np.inf), t0)
    t1 = np.where(d == 0, np.where(inside, np.inf, -np.inf), t1)
    near = np.max(np.minimum(t0, t1), -1)
    far = np.min(np.maximum(t0, t1), -1)
    t = np.where((near <= far) & (far >= 0), np.maximum(near, 0), np.inf)
    return np.minimum(t.min(-1), max_range)


def _random_map(seed: int, fill: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.random((H, W)) < fill


def _grids(blocked, origin=(-1.3, 2.1)):
    return build_grids([blocked], [RES], [origin], margin=0.2, reach=0.3, clear=0.5)


def _bordered(blocked):  # the map's outside as cells, for the box reference
    b = np.pad(blocked, 1, constant_values=True)
    return b


def _caster(res: float, max_range: float, steps: int | None = None, leftover: int | None = 6):
    bound = ray_steps(max_range, res)
    return jax.jit(
        jax.vmap(
            lambda grids, o, a: cast_rays_grid(
                grids, 0, o, jnp.cos(a), jnp.sin(a), max_range, bound, steps, leftover
            ),
            (None, 0, None),
        )
    )


_cast = _caster(RES, MAX_RANGE)
# 2 skipping steps for all, then 6 of the 64 rays gathered, then the rest
FINE_RANGE = 1.2
_cast_fine = _caster(FINE, FINE_RANGE, steps=2)
# the default stages after 2 steps: 21 rays gathered for 16 steps, then 5 until done
_cast_stages = _caster(FINE, FINE_RANGE, steps=2, leftover=None)


@pytest.mark.parametrize("walk", ["plain", "skipping", "stages"])
@pytest.mark.parametrize("seed", range(3))
def test_grid_lidar_matches_float64_boxes(seed, walk):
    rng = np.random.default_rng(seed)
    blocked = _random_map(seed, fill=0.04 + 0.1 * seed)
    fine = walk != "plain"
    res = FINE if fine else RES
    cast = {"plain": _cast, "skipping": _cast_fine, "stages": _cast_stages}[walk]
    max_range = FINE_RANGE if fine else MAX_RANGE
    origin = np.array([-1.3, 2.1])
    grids = build_grids([blocked], [res], [origin], margin=0.2, reach=0.3)
    boxes = _cell_boxes(_bordered(blocked), res, origin - res)
    free = np.argwhere(~blocked)[rng.integers(0, (~blocked).sum(), 24)]
    starts = origin + (free[:, ::-1] + rng.uniform(0.01, 0.99, (24, 2))) * res
    angles = rng.uniform(-np.pi, np.pi, 64).astype(np.float32)
    got = np.asarray(cast(grids, jnp.asarray(starts, jnp.float32), jnp.asarray(angles)))
    want = np.stack([ref_ranges(boxes, s, angles.astype(np.float64), max_range) for s in starts])
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_grid_lidar_corners_grazing_axes_and_inside():
    blocked = np.zeros((H, W), bool)
    blocked[5, 5] = True  # one cell, diagonal from (4, 4)
    blocked[3, 8:12] = True  # a wall along x
    origin = np.zeros(2)
    grids = _grids(blocked, origin)
    c = (np.array([4, 4]) + 0.5) * RES  # centre of cell (4, 4)
    a = np.float32(np.pi / 4)
    # 45 degrees from a cell centre passes exactly through the corner (5, 5)
    r = np.asarray(_cast(grids, jnp.asarray([c], jnp.float32), jnp.asarray([a])))[0, 0]
    np.testing.assert_allclose(r, np.hypot(0.5, 0.5) * RES, rtol=1e-5)
    # a corner touched by the cell beside the one entered: from the centre of (6, 4)
    # at 135 degrees the ray passes the corner shared with (5, 5)
    c2 = (np.array([6, 4]) + 0.5) * RES
    r = _cast(grids, jnp.asarray([c2], jnp.float32), jnp.asarray([np.float32(3 * np.pi / 4)]))
    np.testing.assert_allclose(np.asarray(r)[0, 0], np.hypot(0.5, 0.5) * RES, rtol=1e-5)
    # grazing: a ray along x just above the wall's top face misses it, just below hits
    y_top = 4 * RES
    angles = jnp.asarray([0.0], jnp.float32)
    above = np.asarray(_cast(grids, jnp.asarray([[1.0, y_top + 1e-4]]), angles))[0, 0]
    below = np.asarray(_cast(grids, jnp.asarray([[1.0, y_top - 1e-4]]), angles))[0, 0]
    np.testing.assert_allclose(above, W * RES - 1.0, rtol=1e-5)  # the map's edge
    np.testing.assert_allclose(below, 8 * RES - 1.0, rtol=1e-5)
    # axis-parallel rays (dx or dy exactly 0) and a ray from inside a blocked cell
    four = jnp.asarray([0.0, np.pi / 2, np.pi, -np.pi / 2], jnp.float32)
    r = np.asarray(_cast(grids, jnp.asarray([[0.3, 0.3]]), four))[0]
    np.testing.assert_allclose(r, [MAX_RANGE, 2.7, 0.3, 0.3], rtol=1e-5)
    inside = (np.array([5, 5]) + 0.5) * RES
    assert (np.asarray(_cast(grids, jnp.asarray([inside], jnp.float32), four)) == 0).all()


def _ref_swept(boxes, p0, p1, r):
    """Float64 capsule-box contact by dense sampling of the chord (exact enough at
    1e-4 of a cell for the margins used)."""
    s = np.linspace(0, 1, 2001)[:, None]
    pts = p0 + s * (p1 - p0)
    q = np.clip(pts[:, None], boxes[None, :, :2], boxes[None, :, 2:])
    return bool(np.linalg.norm(pts[:, None] - q, axis=-1).min() < r)


def test_swept_hit_and_nearest_match_references():
    rng = np.random.default_rng(7)
    blocked = _random_map(11, fill=0.15)
    origin = np.array([0.5, -0.5])
    grids = _grids(blocked, origin)
    boxes = _cell_boxes(_bordered(blocked), RES, origin - RES)
    n = 200
    p0 = origin + rng.uniform(0.2, [W * RES - 0.2, H * RES - 0.2], (n, 2))
    p1 = p0 + rng.uniform(-0.04, 0.04, (n, 2))
    r = rng.uniform(0.05, 0.25, n)
    got = np.asarray(
        jax.jit(grid_swept_hit)(
            grids, 0, jnp.asarray(p0, jnp.float32), jnp.asarray(p1, jnp.float32), jnp.asarray(r)
        )
    )
    want = np.array([_ref_swept(boxes, a, b, rr) for a, b, rr in zip(p0, p1, r)])
    # a contact decided within 1e-4 m either way is float32's, not the algorithm's
    dist = np.array(
        [np.linalg.norm(a - np.clip(a, boxes[:, :2], boxes[:, 2:]), axis=-1).min() for a in p0]
    )
    close = np.abs(dist - r) < 0.05  # near-contacts: the sampled reference decides
    assert (got == want).all(), np.nonzero(got != want)
    assert close.any() and got.any() and (~got).any()
    d, q = jax.jit(grid_nearest)(grids, 0, jnp.asarray(p0, jnp.float32))
    exact = np.minimum(dist, 0.5)  # exact up to clear (0.5 m), saturated beyond
    np.testing.assert_allclose(np.asarray(d)[dist < 0.5], exact[dist < 0.5], atol=1e-5)
    assert (np.asarray(d)[dist >= 0.5] <= dist[dist >= 0.5] + 1e-5).all()
    found = dist < 0.5
    np.testing.assert_allclose(
        np.linalg.norm(np.asarray(q)[found] - p0[found], axis=-1), dist[found], atol=1e-5
    )


@pytest.fixture(scope="module")
def map_env(tmp_path_factory):
    # two maps: the shipped office and a small room (padded to the office's grid)
    small = np.zeros((40, 50), bool)
    small[18:22, 10:40] = True
    room = save_map(
        OccupancyMap(small, np.zeros_like(small), 0.1, (5.0, -2.0, 0.0)),
        tmp_path_factory.mktemp("maps") / "room.yaml",
    )
    cfg = jaxnav.load_config(
        None,
        [
            "env.scenario.name=map",
            f"env.scenario.maps=[maps/office.yaml,{room}]",
            "env.num_agents=2",
            "env.lidar.num_beams=16",
            "env.scenario.max_pedestrians=2",
            "env.scenario.num_pedestrians=[2,2]",
        ],
    )
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    keys = jax.random.split(jax.random.PRNGKey(3), 32)
    obs, state = jax.jit(jax.vmap(env.reset, (0, None)))(keys, params)
    return cfg, env, params, obs, state


def test_map_scenario_places_reachable_clear_starts_and_goals(map_env):
    from scipy import ndimage

    cfg, env, params, obs, state = map_env
    # the grids are shared: worlds hold only an index, no per-world copy of the cells
    g = np.asarray(state.world.grid)
    assert state.world.grid.shape == (32,) and set(g.tolist()) == {0, 1}
    assert all(x.size < 32 * 200 for x in jax.tree_util.tree_leaves(state.world))
    assert params.grids.blocked.shape == (2, 162, 202)  # the office's 160 x 200 + border
    room = g == 1  # the small room: its own bounds, starts on either side of its wall
    np.testing.assert_allclose(
        np.asarray(state.world.bounds)[room], [[5.0, -2.0, 10.0, 2.0]] * room.sum()
    )
    pos = np.asarray(state.agents.pos)[room]
    assert ((pos[..., 0] > 5.0) & (pos[..., 0] < 10.0) & (np.abs(pos[..., 1]) < 2.0)).all()
    sel = ~room
    state = jax.tree_util.tree_map(lambda x: x[sel], state)
    blocked = np.asarray(params.grids.blocked[0])[1:161, 1:201]
    boxes = _cell_boxes(blocked, 0.05, (0.0, 0.0))
    margin = cfg.env.scenario.clearance
    labels, _ = ndimage.label(ndimage.distance_transform_edt(~blocked) * 0.05 > 0.12)
    for p in np.concatenate([np.asarray(state.agents.pos), np.asarray(state.agents.goal)], 1):
        for i, q in enumerate(p):
            gap = np.linalg.norm(q - np.clip(q, boxes[:, :2], boxes[:, 2:]), axis=-1).min()
            assert gap > float(state.agents.radius[0, i % 2]) + margin - 1e-4
    cell = lambda q: labels[int(q[1] / 0.05), int(q[0] / 0.05)]  # noqa: E731
    for s, g in zip(
        np.asarray(state.agents.pos).reshape(-1, 2), np.asarray(state.agents.goal).reshape(-1, 2)
    ):
        assert cell(s) > 0 and cell(s) == cell(g)  # the goal is reachable from the start
    assert np.isfinite(np.asarray(obs)).all()


def test_map_robot_driving_into_a_wall_collides_as_wall(map_env):
    cfg, env, params, _, states = map_env
    state = jax.tree_util.tree_map(lambda x: x[0], states)
    state = state.replace(world=map_world(params.grids, 0, env.spec))  # the office
    # put robot 0 just below the corridor's lower wall (y 3.3-3.4 m), facing it
    a = state.agents
    a = a.replace(
        pos=a.pos.at[0].set(jnp.array([3.0, 3.3 - a.radius[0] - 0.01])),
        theta=a.theta.at[0].set(jnp.pi / 2),
        vel=a.vel.at[0].set(jnp.array([0.2, 0.0])),
    )
    state = state.replace(agents=a)
    _, state, *_, info = jax.jit(env.step)(jax.random.PRNGKey(1), state, jnp.ones((2, 2)), params)
    assert int(info["collision_kind"][0]) == KIND_WALL
    # the collided robot stayed put: its new scan sees the wall 1 cm beyond its disc
    ahead = env.num_beams // 2  # a full-circle lidar's beam B/2 looks straight ahead
    gap = float(a.radius[0]) + 0.01  # from the lidar at the robot's centre
    np.testing.assert_allclose(float(state.scans[0, -1, ahead]), gap, atol=2e-3)


def test_map_config_errors_name_the_field(tmp_path):
    with pytest.raises(ConfigError, match="env.scenario.map"):
        jaxnav.load_config(None, ["env.scenario.name=map"])
    with pytest.raises(ConfigError, match="env.scenario.map.*nope.yaml"):
        env_cfg = jaxnav.load_config(
            None, ["env.scenario.name=map", "env.scenario.map=nope.yaml"]
        ).env
        jaxnav.make_env(env_cfg)
    m = OccupancyMap(np.zeros((4, 4), bool), np.zeros((4, 4), bool), 0.5, (0.0, 0.0, 0.3))
    path = save_map(m, tmp_path / "rot.yaml")
    with pytest.raises(ConfigError, match="origin.*yaw"):
        jaxnav.make_env(
            jaxnav.load_config(None, ["env.scenario.name=map", f"env.scenario.map={path}"]).env
        )


def test_map_suite_names_the_map_and_fails_cleanly():
    suite = get_suite("map:maps/office.yaml")
    assert suite.env["scenario"]["name"] == "map" and suite.horizon_m == 18.0
    with pytest.raises(ConfigError, match="nope.yaml.*not found"):
        get_suite("map:nope.yaml")
