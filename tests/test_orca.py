"""ORCA baseline: agreement with RVO2 (pyrvo) to float32 rounding, a 20-agent circle swap,
the controller through the real env (holonomic and diff drive) and the pedestrian
policy's reciprocity."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.baselines import orca_controller
from jaxnav.baselines.orca import _orca, orca_pedestrian_policy, orca_velocities
from jaxnav.sim.collision import KIND_NONE
from jaxnav.sim.types import Agents, EnvState, Pedestrians, World

# RVO2 comparison scenes: the same parameters on both sides
NEIGHBOR_DIST, MAX_NEIGHBORS, HORIZON, HORIZON_OBST, DT = 3.0, 4, 2.0, 1.0, 0.25
AGENT_WORLDS, SEGMENT_WORLDS, N_MAX = 1000, 400, 8
TIGHT = 1e-4  # m/s: agreement on nearly every agent (both sides compute in float32)
LOOSE = 1e-3  # m/s: the worst LP3 objective gap allowed where the velocities differ
NUM_LINES = min(MAX_NEIGHBORS, N_MAX) + 1  # padded half-planes per agent: neighbours, wall
# Every program here runs for well under a second, but LLVM's optimization of the ORCA
# loops took about 2/3 of its compile time: compile with the backend optimizer off.
FAST_COMPILE = {"xla_backend_optimization_level": 0}


def _random_scenes(rng: np.random.Generator, worlds: int, counts: np.ndarray) -> dict:
    """Crowded random discs (float32): about 1 in 6 agents overlaps a neighbour or has an
    infeasible LP, so all of RVO2's branches are exercised."""
    n = N_MAX

    def velocities(scale: float, vmax: np.ndarray) -> np.ndarray:
        ang = rng.uniform(-np.pi, np.pi, (worlds, n))
        speed = rng.uniform(0, scale, (worlds, n)) * vmax
        return np.stack([np.cos(ang) * speed, np.sin(ang) * speed], -1)

    vmax = rng.uniform(0.5, 2.0, (worlds, n))
    mid = rng.uniform(-1, 1, (worlds, 2))
    ang = rng.uniform(0, np.pi, worlds)
    half = 0.5 * rng.uniform(0.5, 3.0, worlds)[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    scene = {
        "pos": rng.uniform(-2, 2, (worlds, n, 2)),
        "vel": velocities(1.0, vmax),
        "radius": rng.uniform(0.2, 0.5, (worlds, n)),
        "pref": velocities(1.3, vmax),  # some preferred speeds above max_speed
        "vmax": vmax,
        "segment": np.concatenate([mid - half, mid + half], -1)[:, None],
    }
    scene = {k: v.astype(np.float32) for k, v in scene.items()}
    scene["count"] = counts
    return scene


def _rvo2(scene: dict, w: int, with_segment: bool) -> list[tuple]:
    """RVO2's new velocity, ORCA lines and obstacle-line count of each agent of world w."""
    from pyrvo import RVOSimulator

    sim = RVOSimulator()
    sim.set_time_step(DT)
    if with_segment:
        seg = scene["segment"][w, 0].tolist()
        sim.add_obstacle([tuple(seg[:2]), tuple(seg[2:])])  # a 2-vertex obstacle
        sim.process_obstacles()
    for i in range(scene["count"][w]):
        sim.add_agent(
            tuple(scene["pos"][w, i].tolist()),
            NEIGHBOR_DIST,
            MAX_NEIGHBORS,
            HORIZON,
            HORIZON_OBST,
            float(scene["radius"][w, i]),
            float(scene["vmax"][w, i]),
            tuple(scene["vel"][w, i].tolist()),
        )
        sim.set_agent_pref_velocity(i, tuple(scene["pref"][w, i].tolist()))
    sim.do_step()
    out = []
    for i in range(scene["count"][w]):
        lines = [sim.get_agent_orca_line(i, k) for k in range(sim.get_agent_num_orca_lines(i))]
        num_obst = len(lines) - sim.get_agent_num_agent_neighbors(i)
        out.append((sim.get_agent_velocity(i).to_tuple(), lines, num_obst))
    return out


@pytest.fixture(scope="module")
def rvo2_comparison():
    """Both comparison sets (agents only; agents and one wall) solved by one batched,
    jitted call (one compile) and by RVO2."""
    pytest.importorskip("pyrvo")
    rng = np.random.default_rng(0)
    counts = np.concatenate([rng.integers(4, N_MAX + 1, AGENT_WORLDS), np.full(SEGMENT_WORLDS, 4)])
    scene = _random_scenes(rng, AGENT_WORLDS + SEGMENT_WORLDS, counts)
    has_segment = np.arange(len(counts)) >= AGENT_WORLDS
    present = np.arange(N_MAX)[None] < counts[:, None]

    def world(pos, vel, radius, pref, vmax, present, segment, seg_on):
        mask = jnp.broadcast_to(present[None], (N_MAX, N_MAX))
        return _orca(
            pos, vel, radius, pref, vmax, mask,
            jnp.zeros((0, 3)), jnp.zeros((0,), bool), segment, seg_on[None],
            HORIZON, HORIZON_OBST, DT, MAX_NEIGHBORS, NEIGHBOR_DIST, None, None,
        )  # fmt: skip

    new, fail = jax.jit(jax.vmap(world), compiler_options=FAST_COMPILE)(
        scene["pos"],
        scene["vel"],
        scene["radius"],
        scene["pref"],
        scene["vmax"],
        present,
        scene["segment"],
        has_segment,
    )
    new, fail = np.asarray(new), np.asarray(fail)
    rows = []  # (world, agent, ours, rvo2, lines, num_obst, lp3)
    for w in range(len(counts)):
        for i, (ref, lines, num_obst) in enumerate(_rvo2(scene, w, has_segment[w])):
            lp3 = fail[w, i] < NUM_LINES  # linearProgram2 failed: linearProgram3 ran
            rows.append((w, i, new[w, i], np.asarray(ref), lines, num_obst, lp3))
    return rows, scene, has_segment


def _violation(x: np.ndarray, lines: list) -> np.ndarray:
    """How far (m/s) velocity x is on the forbidden side of each RVO2 line (float64)."""
    d = np.array([ln[0] for ln in lines], np.float64).reshape(-1, 2)
    p = np.array([ln[1] for ln in lines], np.float64).reshape(-1, 2)
    diff = p - x[None].astype(np.float64)
    return d[:, 0] * diff[:, 1] - d[:, 1] * diff[:, 0]


def _check_against_rvo2(rows: list, min_lp3: float) -> None:
    err = np.array([np.linalg.norm(r[2] - r[3]) for r in rows])
    lp3 = np.array([r[6] for r in rows])
    # the infeasible case (linearProgram3) is exercised, not just the easy one
    assert lp3.mean() >= min_lp3, lp3.mean()
    assert np.quantile(err, 0.995) <= TIGHT, np.quantile(err, 0.995)
    assert np.max(err[~lp3]) <= 1e-5, np.max(err[~lp3])  # feasible LPs: a unique optimum
    # Larger gaps only where the LP is infeasible: linearProgram3's min-max objective is
    # then nearly flat along a strip between almost anti-parallel half-planes, and float
    # rounding moves the result along it. Both velocities must be equally good.
    for r, e in zip(rows, err):
        if e > TIGHT:
            assert r[6], "a feasible LP disagrees"
            lines, k = r[4], r[5]
            ours, ref = _violation(r[2], lines), _violation(r[3], lines)
            assert abs(ours[k:].max() - ref[k:].max()) <= LOOSE, (ours, ref)
            if k:
                assert ours[:k].max() <= max(ref[:k].max(), 0.0) + LOOSE  # walls stay hard


def test_matches_rvo2_agents(rvo2_comparison):
    rows, scene, has_segment = rvo2_comparison
    rows = [r for r in rows if not has_segment[r[0]]]
    assert len(rows) >= 4000
    clipped = []
    for w, i, _, ref, *_ in rows:
        pref, vmax = scene["pref"][w, i], scene["vmax"][w, i]
        clipped.append(np.linalg.norm(ref - pref * min(1.0, vmax / np.linalg.norm(pref))))
    assert np.mean(np.array(clipped) > 0.05) > 0.3  # the constraints bind
    _check_against_rvo2(rows, min_lp3=0.05)


def test_matches_rvo2_wall_segment(rvo2_comparison):
    rows, _, has_segment = rvo2_comparison
    rows = [r for r in rows if has_segment[r[0]]]
    with_wall = np.mean([r[5] > 0 for r in rows])
    assert with_wall > 0.4, with_wall  # most agents got an obstacle half-plane from RVO2
    _check_against_rvo2(rows, min_lp3=0.02)


def _rvo2_circle(start: np.ndarray, radius: float, horizon: float, dt: float, steps: int):
    """RVO2 on the circle swap: (steps,) smallest edge gap and largest goal distance."""
    from pyrvo import RVOSimulator

    n, goal = len(start), -start
    sim = RVOSimulator()
    sim.set_time_step(dt)
    for k in range(n):
        sim.add_agent(tuple(start[k].tolist()), 10.0, 10, horizon, 1.0, radius, 1.0, (0.0, 0.0))
    gaps, worst = [], []
    for _ in range(steps):
        pos = np.array([sim.get_agent_position(k).to_tuple() for k in range(n)], np.float32)
        to_goal = goal - pos
        dist = np.linalg.norm(to_goal, axis=-1, keepdims=True)
        pref = (to_goal / np.maximum(dist, 1e-9) * np.minimum(1.0, dist / dt)).astype(np.float32)
        for k in range(n):
            sim.set_agent_pref_velocity(k, tuple(pref[k].tolist()))
        sim.do_step()
        pos = np.array([sim.get_agent_position(k).to_tuple() for k in range(n)])
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + 1e9 * np.eye(n)
        gaps.append(d.min() - 2 * radius)
        worst.append(np.linalg.norm(goal - pos, axis=-1).max())
    return np.array(gaps), np.array(worst)


def test_circle_20_no_overlap_all_arrive():
    """20 ORCA agents (r = 0.5 m, 1 m/s) swap across a ring of radius 8 m in a lax.scan.

    The ring is jittered by 0.02 rad: on an exact ring ORCA (RVO2 too) jams symmetrically
    around the centre. Pure ORCA is not overlap-free in discrete time: in the crush the
    LPs become infeasible and linearProgram3's least-violation velocities interpenetrate
    slightly, in proportion to the step (RVO2 on this scene: about 5 cm at dt = 0.2 s,
    1 cm at 0.1 s, 0.5 cm at 0.05 s). So the bound is 2 cm at dt = 0.1 s, and, where pyrvo
    is installed, RVO2 run on the same scene must give the same closest approach and
    arrival step (the two implementations track each other for the whole run).
    """
    n, ring, radius_m, horizon, dt, steps = 20, 8.0, 0.5, 5.0, 0.1, 400
    ang = 2 * np.pi * np.arange(n) / n + 0.02 * np.random.default_rng(0).normal(size=n)
    start = (ring * np.stack([np.cos(ang), np.sin(ang)], -1)).astype(np.float32)
    goal = -jnp.asarray(start)
    radius = jnp.full((n,), radius_m)
    vmax = jnp.full((n,), 1.0)
    i, j = jnp.triu_indices(n, 1)

    def step(carry, _):
        pos, vel = carry
        to_goal = goal - pos
        dist = jnp.linalg.norm(to_goal, axis=-1, keepdims=True)
        pref = to_goal / jnp.maximum(dist, 1e-9) * jnp.minimum(vmax[:, None], dist / dt)
        new = orca_velocities(
            pos, vel, radius, pref, vmax, jnp.ones((n, n), bool),
            jnp.zeros((0, 3)), jnp.zeros((0,), bool), jnp.zeros((0, 4)), jnp.zeros((0,), bool),
            time_horizon=horizon, time_horizon_obst=1.0, dt=dt, max_neighbors=10,
            neighbor_dist=10.0,
        )  # fmt: skip
        pos = pos + new * dt
        gap = jnp.linalg.norm(pos[i] - pos[j], axis=-1) - radius[i] - radius[j]
        return (pos, new), (jnp.min(gap), jnp.max(jnp.linalg.norm(goal - pos, axis=-1)))

    init = (jnp.asarray(start), jnp.zeros((n, 2)))
    run = jax.jit(lambda: jax.lax.scan(step, init, None, steps), compiler_options=FAST_COMPILE)
    _, (gaps, worst) = run()
    gaps, worst = np.asarray(gaps), np.asarray(worst)
    assert gaps.min() >= -0.02, gaps.min()
    arrived = np.flatnonzero(worst < 0.05)  # every agent within 5 cm of its goal
    assert arrived.size > 0 and arrived[0] * dt <= 36.0, worst[-1]  # 16 m alone: 16 s
    try:
        import pyrvo  # noqa: F401
    except ImportError:
        return
    ref_gaps, ref_worst = _rvo2_circle(start, radius_m, horizon, dt, steps)
    assert abs(gaps.min() - ref_gaps.min()) <= 1e-4, (gaps.min(), ref_gaps.min())
    assert np.flatnonzero(ref_worst < 0.05)[0] == arrived[0]


def _rollout(env, params, act, num_worlds: int, seed: int = 0):
    """(W, N) success and collision kind after params.max_steps steps of ``act`` in
    ``num_worlds`` worlds of the bare env (no autoreset: finished agents stay done)."""
    steps = int(params.max_steps)

    def one(key):
        k_reset, k_run = jax.random.split(key)
        obs, state = env.reset(k_reset, params)

        def body(carry, k):
            obs, state = carry
            obs, state, *_ = env.step(k, state, act(k, obs, state, params), params)
            return (obs, state), None

        (_, state), _ = jax.lax.scan(body, (obs, state), jax.random.split(k_run, steps))
        return state.agents.success, state.agents.collision

    keys = jax.random.split(jax.random.PRNGKey(seed), num_worlds)
    success, collision = jax.jit(jax.vmap(one), compiler_options=FAST_COMPILE)(keys)
    return np.asarray(success), np.asarray(collision)


def test_controller_holonomic_crossings():
    cfg = jaxnav.load_config(
        None,
        [
            "env.num_agents=4",
            "env.dynamics=holonomic",
            "env.scenario.name=crossings",
            "env.scenario.arena=[10,10]",
            "env.lidar.num_beams=8",  # unused by ORCA; keeps the compile small
        ],
    )
    env, params = jaxnav.make_env(cfg.env)
    env = env.unwrapped
    success, collision = _rollout(env, params, orca_controller(env), num_worlds=8)
    # measured: ORCA 32 of 32 arrive, none collide; greedy_action 16 arrive, 16 collide
    assert success.mean() >= 0.9, success.mean()
    assert (collision != KIND_NONE).mean() <= 0.05, collision


def test_controller_diff_drive_circle_swap():
    """Differential drive (the default TurtleBot3 burger) on the 4-robot circle swap:
    the velocity -> (v, omega) mapping gets every robot home without a collision, where
    greedy-to-goal (jaxnav.baselines.greedy_action) drives all 4 into each other at the
    centre (measured: 0 of 16 robots arrive, all 16 collide). The swap is exactly
    symmetric: a 5 s horizon and RVO2-style random pushes on the preferred velocity (30%
    of max_v) keep ORCA from jamming symmetrically (with neither, all 16 stall)."""
    cfg = jaxnav.load_config(
        None,
        [
            "env.num_agents=4",
            "env.scenario.name=circle-swap",
            "env.scenario.arena=[6,6]",
            "env.scenario.swap_radius=2",
            "env.lidar.num_beams=8",
        ],
    )
    env, params = jaxnav.make_env(cfg.env)
    env = env.unwrapped
    assert env.kind == "diff"
    act = orca_controller(env, time_horizon=5.0, pref_noise=0.3)
    success, collision = _rollout(env, params, act, num_worlds=4)
    assert success.mean() >= 0.75, success.mean()
    assert np.all(collision == KIND_NONE), collision


def _robot_and_pedestrians(robot_done: bool, ped_pos, ped_vel, ped_speed, ped_mask) -> EnvState:
    """One robot of radius 0.2 m standing at (2, 0) in an open 20 m square, and the
    given pedestrians (radius 0.25 m, no waypoint loops: they keep their heading)."""
    world = World(
        segments=jnp.zeros((0, 4)),
        segment_mask=jnp.zeros((0,), bool),
        circles=jnp.zeros((0, 3)),
        circle_mask=jnp.zeros((0,), bool),
        bounds=jnp.array([-10.0, -10.0, 10.0, 10.0]),
    )
    agents = Agents(
        pos=jnp.array([[2.0, 0.0]]),
        theta=jnp.zeros(1),
        vel=jnp.zeros((1, 2)),
        radius=jnp.full((1,), 0.2),
        max_v=jnp.ones(1),
        goal=jnp.zeros((1, 2)),
        done=jnp.array([robot_done]),
        success=jnp.zeros(1, bool),
        collision=jnp.zeros(1, jnp.int32),
        lidar_offset=jnp.zeros(1),
        range_scale=jnp.ones(1),
        present=jnp.ones(1, bool),
    )
    m = len(ped_mask)
    peds = Pedestrians(
        pos=jnp.asarray(ped_pos, jnp.float32),
        vel=jnp.asarray(ped_vel, jnp.float32),
        radius=jnp.full((m,), 0.25),
        mask=jnp.asarray(ped_mask),
        waypoints=jnp.zeros((m, 0, 2)),
        wp_index=jnp.zeros(m, jnp.int32),
        speed=jnp.asarray(ped_speed, jnp.float32),
    )
    return EnvState(world, agents, peds, jnp.zeros((), jnp.int32), jnp.zeros((1, 2)),
                    jnp.zeros((1, 1, 8)))  # fmt: skip


def test_pedestrian_policy_reciprocates_with_robots():
    """Pedestrians treat a running robot as a reciprocal ORCA agent (they take half of
    the avoidance) and a finished one as a static disc (all of it)."""
    _, params = jaxnav.make_env(jaxnav.load_config(None, []).env, wrap=False)
    policy = jax.jit(orca_pedestrian_policy("holonomic"), compiler_options=FAST_COMPILE)

    def state(robot_done: bool) -> EnvState:
        # 0 walks at the robot, 1 walks freely, 2 is padding
        return _robot_and_pedestrians(
            robot_done,
            [[0.0, 0.0], [0.0, 5.0], [1.0, 1.0]],
            [[1.0, 0.0], [0.0, 0.8], [1.0, 0.0]],
            [1.0, 0.8, 1.0],
            [True, True, False],
        )

    key = jax.random.PRNGKey(0)
    shared = np.asarray(policy(key, state(False), params))
    alone = np.asarray(policy(key, state(True), params))
    for out in (shared, alone):
        np.testing.assert_array_equal(out[2], 0.0)  # padded
        np.testing.assert_allclose(out[1], [0.0, 0.8], atol=1e-6)  # unhindered: keeps on
        assert np.linalg.norm(out[0]) <= 1.0 + 1e-6
    # the preferred velocity is the current one, so the change is the share of u taken
    dev_shared = np.linalg.norm(shared[0] - [1.0, 0.0])
    dev_alone = np.linalg.norm(alone[0] - [1.0, 0.0])
    assert dev_shared > 0.1, shared
    assert abs(dev_alone / dev_shared - 2.0) < 1e-3, (dev_shared, dev_alone)


@pytest.mark.parametrize("margin", [0.0, 0.1])
def test_pedestrian_keeps_its_margin_from_a_standing_robot(margin):
    """A pedestrian walking (0.8 m/s) just off the centre line of a robot that stands
    still passes it: with ``robot_margin`` it keeps that much space; without one ORCA's
    optimum grazes the robot's disc (the crowd suites' collisions with a standing
    robot)."""
    _, params = jaxnav.make_env(jaxnav.load_config(None, []).env, wrap=False)
    policy = jax.jit(
        orca_pedestrian_policy("holonomic", robot_margin=margin), compiler_options=FAST_COMPILE
    )
    state = _robot_and_pedestrians(False, [[0.0, 0.05]], [[0.8, 0.0]], [0.8], [True])
    key = jax.random.PRNGKey(0)
    gaps = []
    for _ in range(30):  # 6 s at dt = 0.2 s: well past the robot
        vel = policy(key, state, params)
        peds = state.peds.replace(pos=state.peds.pos + vel * params.dt, vel=vel)
        state = state.replace(peds=peds)
        gaps.append(float(jnp.linalg.norm(peds.pos[0] - state.agents.pos[0])) - 0.45)
    assert float(state.peds.pos[0, 0]) > 3.0  # it got past
    assert min(gaps) >= 0.9 * margin - 1e-3, min(gaps)
    assert min(gaps) <= margin + 0.02, min(gaps)  # ORCA passes close: at the margin


def test_controller_rejects_unknown_kind():
    class Fake:
        kind, actions, table = "ackermann", "continuous", None

    with pytest.raises(ValueError, match="ackermann"):
        orca_controller(Fake())


@pytest.mark.parametrize("kind", [False, True])
def test_neighbour_slots_flag_pedestrians_with_neighbor_kind(kind):
    """Hand-placed: pedestrians 1 m ahead and 2 m to the left of a robot facing +x fill
    the first two slots (x, y, vx, vy, radius, flag) nearest first; a padded pedestrian
    leaves the third slot all zeros. With ``env.observation.neighbor_kind`` a
    pedestrian's flag is 2, without it 1 (as every shipped policy was trained)."""
    over = ["env.lidar.num_beams=8", "env.observation.num_neighbors=3"]
    over.append(f"env.observation.neighbor_kind={str(kind).lower()}")
    env, params = jaxnav.make_env(jaxnav.load_config(None, over).env, wrap=False)
    state = _robot_and_pedestrians(
        False,
        [[2.0, 2.0], [3.0, 0.0], [2.5, 0.0]],
        [[0.0, -0.5], [0.3, 0.0], [0.0, 0.0]],
        [0.5, 0.3, 0.0],
        [True, True, False],
    )
    obs, gap = env.observe(state, params)
    lo, hi = env.layout.slices["neighbors"]
    slots = np.asarray(obs[0, lo:hi]).reshape(3, 6)
    flag = 2.0 if kind else 1.0
    np.testing.assert_allclose(slots[0], [1.0, 0.0, 0.3, 0.0, 0.25, flag], atol=1e-6)
    np.testing.assert_allclose(slots[1], [0.0, 2.0, 0.0, -0.5, 0.25, flag], atol=1e-6)
    np.testing.assert_array_equal(slots[2], 0.0)
    np.testing.assert_allclose(float(gap[0]), 1.0 - 0.45, atol=1e-6)
