import math
import subprocess
import sys

import jax
import numpy as np
import pytest
import yaml
from scipy import ndimage  # a dependency of jax itself

import jaxnav
from jaxnav.config import ConfigError
from jaxnav.scenarios import SCENARIOS as REGISTERED
from jaxnav.scenarios.structured import STRUCTURED
from jaxnav.scenarios.world_file import WorldFileError, world_to_yaml_data
from jaxnav.sim import NavEnv

# every registered scenario with its own small example, plus variants worth their own run
SCENARIOS = {name: list(sc.example) for name, sc in REGISTERED.items()}
SCENARIOS["grid:segments"] = [
    "env.num_agents=4",
    "env.dynamics=holonomic",
    "env.scenario.arena=[11,11]",
    "env.scenario.grid_primitive=segments",
    "env.scenario.max_segments=200",
]


def test_every_registered_scenario_is_tested():
    # a new generator gets the validity test below as soon as it is registered
    assert set(REGISTERED) <= {k.split(":")[0] for k in SCENARIOS}
    assert {"random-obstacles", "grid", "stage5"} <= set(REGISTERED)


def _segment_distance(p, seg):
    """float64 distance from points p (P, 2) to each segment of seg (S, 4): (P, S)."""
    p, seg = np.asarray(p, np.float64), np.asarray(seg, np.float64)
    ax, ay, abx, aby = seg[:, 0], seg[:, 1], seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
    apx, apy = p[:, :1] - ax, p[:, 1:] - ay
    t = np.clip((apx * abx + apy * aby) / np.maximum(abx * abx + aby * aby, 1e-12), 0, 1)
    return np.hypot(apx - t * abx, apy - t * aby)


def _check_world(world, agents, clearance=0.0):
    seg = np.asarray(world.segments, np.float64)[np.asarray(world.segment_mask)]
    circ = np.asarray(world.circles)[np.asarray(world.circle_mask)]
    b = np.asarray(world.bounds)
    pos, goal, r = (np.asarray(x) for x in (agents.pos, agents.goal, agents.radius))
    for i in range(pos.shape[0]):
        for p in (pos[i], goal[i]):
            assert b[0] + r[i] <= p[0] <= b[2] - r[i] and b[1] + r[i] <= p[1] <= b[3] - r[i]
            if len(seg):
                assert (_segment_distance(p[None], seg) > r[i] + clearance - 1e-5).all()
            if len(circ):
                assert (np.linalg.norm(circ[:, :2] - p, axis=-1) > circ[:, 2] + r[i]).all()
            for bx in np.asarray(world.boxes)[np.asarray(world.box_mask)]:
                assert np.linalg.norm(p - np.clip(p, bx[:2], bx[2:])) > r[i]
        for j in range(i):  # starts never overlap
            assert np.linalg.norm(pos[i] - pos[j]) > r[i] + r[j]


def _reachable(world, radii, starts, goals, res: float = 0.04) -> list[bool]:
    """Flood fill over a grid of disc centres (cell ``res`` m) that keep each agent's
    radius off every wall, pillar and bound: is each goal's cell connected to its start's?
    (The start's cell itself need not be free: the fill spreads from it into its free
    neighbours.)"""
    seg = np.asarray(world.segments, np.float64)[np.asarray(world.segment_mask)]
    circ = np.asarray(world.circles, np.float64)[np.asarray(world.circle_mask)]
    b = np.asarray(world.bounds, np.float64)
    xs, ys = np.arange(b[0], b[2], res) + res / 2, np.arange(b[1], b[3], res) + res / 2
    p = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    # each cell centre's distance to the nearest wall and pillar, once for all agents
    wall = _segment_distance(p, seg).min(-1) if len(seg) else np.full(len(p), np.inf)
    pillar = np.full(len(p), np.inf)
    if len(circ):
        pillar = (np.linalg.norm(p[:, None] - circ[:, :2], axis=-1) - circ[:, 2]).min(-1)
    shape = (len(xs), len(ys))
    cell = lambda q: tuple(min(int((q[k] - b[k]) / res), shape[k] - 1) for k in (0, 1))
    out = []
    for r, start, goal in zip(radii, starts, goals):
        free = (p > b[:2] + r).all(-1) & (p < b[2:] - r).all(-1) & (wall > r) & (pillar > r)
        labels, _ = ndimage.label(free.reshape(shape))  # 4-connected regions, from 1
        (i, j), g = cell(start), cell(goal)
        near = [(i, j), (i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)]
        start_regions = {labels[n] for n in near if 0 <= n[0] < shape[0] and 0 <= n[1] < shape[1]}
        out.append(g == (i, j) or (labels[g] > 0 and labels[g] in start_regions))
    return out


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_generators_yield_valid_worlds(name):
    overrides = [f"env.scenario.name={name.split(':')[0]}", *SCENARIOS[name]]
    cfg = jaxnav.load_config(None, overrides)
    env = NavEnv(cfg.env)
    params = env.default_params()
    n = 16 if name in STRUCTURED else 64
    worlds = jax.jit(jax.vmap(lambda k: env.generate(k, params)))(
        jax.random.split(jax.random.PRNGKey(0), n)
    )
    worlds = jax.device_get(worlds)  # numpy from here on: no per-world device ops
    for w in range(n):
        world, agents, _ = jax.tree_util.tree_map(lambda x, w=w: x[w], worlds)
        _check_world(world, agents, clearance=0.0)
        if name in STRUCTURED:  # every goal reachable, with the robot's own radius
            radii = np.asarray(agents.radius, np.float64) * 0.999
            assert all(_reachable(world, radii, agents.pos, agents.goal))
    if name == "turtlebot3-world":  # inside the hexagon, around the 3 x 3 pillars
        assert (np.asarray(worlds[0].segment_mask).sum(-1) == 6).all()
        assert (np.asarray(worlds[0].circle_mask).sum(-1) == 9).all()
        centre = np.asarray(params.scenario.arena) / 2
        apothem = 0.5 * float(np.min(np.asarray(params.scenario.arena))) * math.cos(math.pi / 6)
        assert (np.linalg.norm(np.asarray(worlds[1].pos) - centre, axis=-1) < apothem).all()
    if name in ("rooms", "corridor"):  # doorways move between worlds
        assert len({tuple(np.round(np.asarray(s), 4)) for s in worlds[0].segments[:, 5]}) > 1
    if name == "circle-swap":  # antipodal goals
        a = jax.tree_util.tree_map(lambda x: x[0], worlds[1])
        centre = np.asarray(params.scenario.arena) / 2
        np.testing.assert_allclose(
            np.asarray(a.pos) + np.asarray(a.goal), 2 * centre + 0 * a.pos, atol=1e-4
        )
    if name == "grid":  # 36 of 121 cells are blocks: unit boxes inside the walled room
        assert (np.asarray(worlds[0].box_mask).sum(-1) == 36).all()
        assert (np.asarray(worlds[0].segment_mask).sum(-1) == 4).all()
        b = np.asarray(worlds[0].boxes)[np.asarray(worlds[0].box_mask)]
        np.testing.assert_allclose(b[:, 2:] - b[:, :2], 1.0)
        assert (b == np.round(b)).all()
    if name == "grid:segments":  # the same blocks as 4 edges each, plus the arena walls
        assert (np.asarray(worlds[0].segment_mask).sum(-1) == 4 + 4 * 36).all()
    if name == "random-obstacles":  # obstacle counts vary across worlds
        n = np.asarray(worlds[0].circle_mask).sum(-1)
        assert n.min() < n.max()


def test_bank_resets_draw_pregenerated_worlds():
    cfg = jaxnav.load_config(None, ["env.scenario.bank_size=4", "env.lidar.num_beams=4"])
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    reset = jax.jit(env.reset)
    starts = {
        tuple(np.round(np.asarray(reset(jax.random.PRNGKey(i), params)[1].agents.pos[0]), 5))
        for i in range(20)
    }
    bank = {tuple(np.round(p, 5)) for p in np.asarray(params.bank[1].pos[:, 0])}
    assert starts <= bank and len(starts) > 1


def _world_yaml(tmp_path, data, name="w.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize(
    "scenario",
    [[], ["env.scenario.name=grid", "env.scenario.arena=[5,5]", "env.scenario.max_boxes=8"]],
)
def test_yaml_round_trip(tmp_path, scenario):
    cfg = jaxnav.load_config(None, ["env.num_agents=2", *scenario])
    env = NavEnv(cfg.env)
    world, agents, _ = jax.jit(env.generate)(jax.random.PRNGKey(5), env.default_params())
    data = world_to_yaml_data(
        world.segments,
        world.segment_mask,
        world.circles,
        world.circle_mask,
        np.asarray(world.bounds)[2:],
        agents.pos,
        agents.goal,
        agents.theta,
        agents.radius,
        agents.max_v,
        world.boxes,
        world.box_mask,
    )
    path = _world_yaml(tmp_path, data)
    cfg2 = jaxnav.load_config(
        None,
        [
            "env.num_agents=2",
            "env.scenario.name=file",
            f"env.scenario.file={path}",
            "env.scenario.max_boxes=8",
        ],
    )
    env2 = NavEnv(cfg2.env)
    world2, agents2, _ = jax.jit(env2.generate)(jax.random.PRNGKey(0), env2.default_params())
    valid = lambda x, m: np.asarray(x)[np.asarray(m)]  # padding order is not kept
    for a, b in (
        (valid(world.segments, world.segment_mask), valid(world2.segments, world2.segment_mask)),
        (valid(world.circles, world.circle_mask), valid(world2.circles, world2.circle_mask)),
        (valid(world.boxes, world.box_mask), valid(world2.boxes, world2.box_mask)),
        (agents.pos, agents2.pos),
        (agents.goal, agents2.goal),
        (agents.theta, agents2.theta),
        (agents.radius, agents2.radius),
        (world.bounds, world2.bounds),
    ):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-6)


GOOD = {
    "arena": [4, 3],
    "walls": [[2, 0, 2, 1.5]],
    "pillars": [[3, 2, 0.3]],
    "agents": [{"start": [0.5, 0.5], "goal": [3.5, 0.5]}],
}


@pytest.mark.parametrize(
    "patch,needle",
    [
        ({"agents": [{"goal": [3.5, 0.5]}]}, "agents[0].start: missing field"),
        ({"arena": [4, float("nan")]}, "arena: non-finite"),
        (
            {"agents": [{"start": [3.0, 2.1], "goal": [3.5, 0.5]}]},
            "agents[0].start: inside pillars[0]",
        ),
        ({"agents": [{"start": [2.05, 0.5], "goal": [3.5, 0.5]}]}, "inside a wall"),
        ({"pillars": [[1, 1, 0.1]] * 9}, "exceed env.scenario.max_circles=8"),
        ({"walls": [[1, 1, 1, 2]] * 6}, "exceed env.scenario.max_segments=8"),
        ({"pillars": [[3, 2, -0.3]]}, "pillars[0]: radius must be > 0"),
        (
            {"agents": [{"start": [0.5, 0.5], "goal": [3.5, 0.5], "radius": -1}]},
            "agents[0].radius: must be > 0",
        ),
        ({"agents": []}, "expected env.num_agents=1 agents"),
        ({"wals": []}, "wals: unknown field"),
        ({"boxes": [[1, 1, 0.5, 2]]}, "boxes[0]: needs xmin < xmax"),
        ({"boxes": [[0.2, 0.2, 0.8, 0.8]]}, "exceed env.scenario.max_boxes=0"),
    ],
)
def test_bad_world_files_fail_naming_field_and_file(tmp_path, patch, needle):
    path = _world_yaml(tmp_path, {**GOOD, **patch}, "bad.yaml")
    cfg = jaxnav.load_config(None, ["env.scenario.name=file", f"env.scenario.file={path}"])
    with pytest.raises(WorldFileError) as e:
        NavEnv(cfg.env)
    assert needle in str(e.value) and "bad.yaml" in str(e.value)


def test_world_file_start_inside_a_box_fails(tmp_path):
    path = _world_yaml(tmp_path, {**GOOD, "boxes": [[0.2, 0.2, 0.8, 0.8]]}, "bad.yaml")
    cfg = jaxnav.load_config(
        None, ["env.scenario.name=file", f"env.scenario.file={path}", "env.scenario.max_boxes=1"]
    )
    with pytest.raises(WorldFileError, match=r"bad.yaml: agents\[0\].start: inside boxes\[0\]"):
        NavEnv(cfg.env)


def test_good_world_file_loads_and_faces_goal(tmp_path):
    path = _world_yaml(tmp_path, GOOD)
    cfg = jaxnav.load_config(None, ["env.scenario.name=file", f"env.scenario.file={path}"])
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(0), params)
    assert float(state.agents.theta[0]) == pytest.approx(0.0)
    assert int(state.world.segment_mask.sum()) == 5  # 4 arena walls + 1
    assert float(state.agents.radius[0]) == pytest.approx(0.105)
    assert not math.isnan(float(state.agents.max_v[0]))


def test_cli_bad_world_file_is_one_line_exit_2(tmp_path):
    path = _world_yaml(tmp_path, {**GOOD, "arena": [4, -1]}, "bad.yaml")
    proc = subprocess.run(
        [
            sys.executable,
            "scripts/render_rollout.py",
            "env.scenario.name=file",
            f"env.scenario.file={path}",
            f"out={tmp_path}/x.gif",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.yaml: arena" in lines[0] and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["env.scenario.name=rooms", "env.scenario.rooms=[3,3]"], "env.scenario.max_segments"),
        (["env.scenario.name=turtlebot3-world"], "env.scenario.max_circles"),
        (["env.scenario.name=stage4"], "env.scenario.num_pedestrians"),
        (["env.scenario.pedestrian_motion=policy"], "env.scenario.pedestrian_motion"),
    ],
)
def test_structured_scenarios_check_their_sizes(overrides, key):
    cfg = jaxnav.load_config(None, overrides)
    with pytest.raises(ConfigError, match=key):
        NavEnv(cfg.env)


def test_unknown_scenario_name():
    cfg = jaxnav.load_config(None, ["env.scenario.name=mazes"])
    with pytest.raises(ConfigError, match="env.scenario.name"):
        NavEnv(cfg.env)


def test_choose_distinct_is_a_uniform_ordered_choice():
    from jaxnav.scenarios.common import choose_distinct

    picks = np.asarray(
        jax.jit(jax.vmap(lambda k: choose_distinct(k, 10, 4)))(
            jax.random.split(jax.random.PRNGKey(0), 20000)
        )
    )
    assert all(len(set(p)) == 4 for p in picks[:500]) and picks.min() >= 0 and picks.max() < 10
    for pos in range(4):  # each index equally likely in each position: 2000 +- 3 sigma
        counts = np.bincount(picks[:, pos], minlength=10)
        assert np.abs(counts - 2000).max() < 3 * math.sqrt(2000 * 0.9)
