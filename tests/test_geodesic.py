"""Geodesic distance fields: against scipy's Dijkstra on the same grid graph, against
hand-computed detours, and wired into the env's ``geodesic`` reward term."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

import jaxnav
from jaxnav.scenarios.common import clear_of_world, world_of
from jaxnav.sim import geodesic
from jaxnav.sim.reward import TERMS

CELLS, RADIUS = 24, 0.1
# a 6 x 4 m arena with a wall from the floor to y = 3 at x = 3: the way from the left
# half to the right half goes over its end at (3, 3)
WALL = world_of(
    jnp.array([[3.0, 0.0, 3.0, 3.0]]),
    jnp.array([True]),
    jnp.zeros((1, 3)),
    jnp.array([False]),
    jnp.array([6.0, 4.0]),
)
GOAL = jnp.array([4.5, 1.0])
_field = jax.jit(geodesic.distance_field, static_argnums=3)
_lookup = jax.jit(geodesic.lookup)


@pytest.fixture(scope="module")
def wall_field():
    return np.asarray(_field(WALL, GOAL, jnp.float32(RADIUS), CELLS))


def test_field_is_dijkstra_on_the_grid_graph(wall_field):
    # the same graph built edge by edge for scipy: free cells, 8 neighbours, diagonals
    # only between two free sides, a super-source joined to the seed cells
    centres = np.asarray(geodesic.cell_centres(WALL, CELLS))
    side = 6.0 / CELLS
    margin = jnp.full((CELLS, CELLS), RADIUS + side / 2)
    free = np.asarray(clear_of_world(WALL, jnp.asarray(centres), margin))
    side = 6.0 / CELLS
    n = CELLS * CELLS
    idx = np.arange(n).reshape(CELLS, CELLS)
    rows, cols, vals = [], [], []
    for i in range(CELLS):
        for j in range(CELLS):
            for di, dj in geodesic._STEPS:
                a, b = i + di, j + dj
                if not (0 <= a < CELLS and 0 <= b < CELLS and free[i, j] and free[a, b]):
                    continue
                if di and dj and not (free[a, j] and free[i, b]):
                    continue
                rows.append(idx[i, j])
                cols.append(idx[a, b])
                vals.append(side * np.hypot(di, dj))
    to_goal = np.linalg.norm(centres - np.asarray(GOAL), axis=-1).ravel()
    seeds = np.flatnonzero(free.ravel() & (to_goal <= geodesic._SEED * side))
    rows += [n] * len(seeds)
    cols += list(seeds)
    vals += list(to_goal[seeds])
    graph = coo_matrix((vals, (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    ref = dijkstra(graph, indices=n)[:n].reshape(CELLS, CELLS)
    assert np.array_equal(np.isinf(ref), np.isinf(wall_field))
    assert np.isinf(wall_field).any() and np.isfinite(wall_field).sum() > n // 3
    fin = np.isfinite(ref)
    np.testing.assert_allclose(wall_field[fin], ref[fin], rtol=1e-5, atol=1e-5)


def test_lookup_follows_the_detour(wall_field):
    f = jnp.asarray(wall_field)
    assert float(_lookup(f, WALL, GOAL, GOAL)) == 0.0
    # near the goal it is the straight distance
    assert float(_lookup(f, WALL, GOAL, GOAL + jnp.array([0.2, 0.1]))) == pytest.approx(
        np.hypot(0.2, 0.1), abs=1e-6
    )
    # from (1.5, 1) the way passes over the wall's end: at least the two straight legs
    # to (3, 3 + RADIUS); at most those legs past the grid's margin (RADIUS + half a
    # cell) 8% longer (8-connected), plus a cell at each end and at the corner
    side = 6.0 / CELLS
    start = jnp.array([1.5, 1.0])
    got = float(_lookup(f, WALL, GOAL, start))
    legs = 2 * np.hypot(1.5, 2.0 + RADIUS)
    assert legs <= got <= 1.082 * 2 * np.hypot(1.5, 2.0 + RADIUS + side / 2) + 3 * side
    # on the goal's side of the wall, straight there (within the 8-connected bound)
    near = jnp.array([4.5, 3.0])
    assert 2.0 <= float(_lookup(f, WALL, GOAL, near)) <= 1.082 * 2.0 + 6.0 / CELLS
    # inside the wall's inflated band: cut off
    assert float(_lookup(f, WALL, GOAL, jnp.array([3.0, 1.0]))) == np.inf


def test_env_geodesic_term():
    """In an empty arena the geodesic term is the straight progress (within the grid's
    8%); the field is built at reset only when the term has a weight."""
    over = [
        "env.lidar.num_beams=8",
        "env.scenario.num_circles=[0,0]",
        "env.scenario.num_walls=[0,0]",
        "env.scenario.max_circles=1",
        "env.scenario.max_segments=4",
        "env.reward.weights.geodesic=1.0",
        "env.reward.geodesic_cells=16",
    ]
    cfg = jaxnav.load_config("ppo.yaml", over)
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    assert env.geodesic_cells == 16
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(3), params)
    assert state.goal_field.shape == (1, 16, 16)
    step = jax.jit(env.step)
    _, _, _, _, _, info = step(jax.random.PRNGKey(4), state, jnp.array([[1.0, 0.0]]), params)
    geo = float(info["reward_terms"]["geodesic"][0])
    w = float(params.reward.weights[TERMS.index("progress")])
    progress = float(info["reward_terms"]["progress"][0]) / w
    assert progress != 0.0 and geo == pytest.approx(progress, rel=0.1, abs=0.01)
    off, _ = jaxnav.make_env(jaxnav.load_config("ppo.yaml", over[:-2]).env, wrap=False)
    assert off.geodesic_cells == 0
