"""Following a global plan (jaxnav.deploy.route): the carrot on hand-placed scans, the
evaluation's plans and its routed controller against the robot side's PolicyRunner."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.deploy.route import RouteSpec, carrot, densify, parse_choice, rotate_in_place

B = 36
ANGLES = -math.pi + 2 * math.pi / B * np.arange(B)  # a full circle, as the simulator's
OPEN = np.full(B, 3.5)  # nothing within range


def _carrot(
    plan, scan, pos=(0.0, 0.0), yaw=0.0, width=0.1, lookahead=1.5, valid=None, xp=np, dev=None
):
    plan = np.asarray(plan, float)
    valid = np.ones(len(plan), bool) if valid is None else np.asarray(valid)
    args = (plan[None], valid[None], np.asarray([pos], float), np.asarray([yaw], float))
    args += (np.asarray(scan, float)[None], ANGLES, np.asarray([width], float))
    if xp is jnp:
        args = tuple(jnp.asarray(a) for a in args)
    point, beyond = carrot(*args, lookahead, xp, deviation=dev)
    return np.asarray(point[0]), float(beyond[0])


def _line(x0, x1, y=0.0, step=0.1):
    xs = np.arange(x0, x1 + 1e-9, step)
    return np.stack([xs, np.full_like(xs, y)], -1)


def _wall_scan(x: float) -> np.ndarray:
    """The beams' ranges with an endless wall across at x (m) ahead of the robot."""
    c = np.cos(ANGLES)
    return np.where(c > 1e-6, np.minimum(x / np.maximum(c, 1e-6), 3.5), 3.5)


def test_route_spec_round_trips_through_policy_json_and_names_bad_keys():
    spec = RouteSpec(lookahead=2.0, clear=0.05, rotate=60.0)
    assert spec.to_dict() == {
        "lookahead": 2.0,
        "inflate": 0.2,
        "clear": 0.05,
        "spacing": 0.1,
        "rotate": 60.0,
    }
    assert RouteSpec.from_dict(spec.to_dict()) == spec
    assert RouteSpec.from_dict({}) == RouteSpec()  # keys left out keep their defaults
    assert RouteSpec().to_dict() == {"lookahead": 1.5, "inflate": 0.2, "spacing": 0.1}
    for data, msg in (
        ({"look": 1.0}, "route.look is not a key"),
        ({"rotate": "60"}, "route.rotate must be a number"),
        ({"deviation": None}, "route.deviation must be a number"),
        ({"lookahead": -1}, "route.lookahead must be a positive number"),
    ):
        with pytest.raises(ValueError, match=msg):
            RouteSpec.from_dict(data)


def test_densify_keeps_the_points_and_bounds_the_steps():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.33]])
    pts = densify(path, 0.25)
    assert len(pts) == 4 + 2 + 1  # 4 steps of 0.25, 2 of 0.165, the end
    np.testing.assert_allclose(pts[[0, 4, -1]], path, atol=1e-12)  # its own points kept
    steps = np.sqrt((np.diff(pts, axis=0) ** 2).sum(-1))
    np.testing.assert_allclose(steps, [0.25] * 4 + [0.165] * 2, atol=1e-12)
    np.testing.assert_allclose(densify(pts, 0.25), pts, atol=0)  # densified: unchanged
    np.testing.assert_allclose(densify(np.array([[2.0, 3.0]]), 0.1), [[2.0, 3.0]])


def test_parse_choice():
    assert parse_choice("off") is None
    assert parse_choice("astar") == RouteSpec()
    assert parse_choice("astar:2.5") == RouteSpec(lookahead=2.5)
    assert parse_choice("astar:2:0.3") == RouteSpec(lookahead=2.0, inflate=0.3)
    assert parse_choice("astar:2:0.3").scan_margin == pytest.approx(0.15)  # half the plan's
    assert parse_choice("astar:2:0.3:0.1:90") == RouteSpec(2.0, 0.3, 0.1, rotate=90.0)
    assert parse_choice("astar:2:0.3:0:inf").rotate == math.inf
    assert parse_choice("astar:2:0.3:0:inf").scan_margin == 0.0
    assert parse_choice("astar:2:0.3:0.1:inf:0.05").deviation == 0.05
    assert parse_choice("astar:1.5:0.2:0.1:inf:inf:60").pursue == 60.0
    assert RouteSpec.from_dict({"pursue": 60}).to_dict()["pursue"] == 60.0
    assert "pursue" not in RouteSpec().to_dict()  # inf: off, left out of policy.json
    bad = ("on", "astar:x", "astar:1:2:3:4:5:6:7", "astar:-1", "astar:1:-0.1", "astar:nan")
    bad += (
        "astar:1:0.2:0.1:inf:inf:120",
        "astar:1:0.2:0.1:inf:inf:nan",
        "astar:1:0.2:0.1:inf:inf:0",
    )
    bad += ("astar:1:0.2:-0.1", "astar:1:0.2:0.1:0", "astar:1:0.2:0.1:nan")
    for text in bad + ("astar:1:0.2:0.1:inf:0",):
        with pytest.raises(ValueError):
            parse_choice(text)


def test_open_way_takes_the_point_a_lookahead_ahead_and_tells_the_way_beyond():
    plan = _line(0.0, 4.0)  # the goal 4 m straight ahead
    point, beyond = _carrot(plan, OPEN)
    np.testing.assert_allclose(point, [1.5, 0.0], atol=1e-9)
    assert beyond == pytest.approx(2.5)
    short = _line(0.0, 2.5)  # the goal within the lookahead: the goal itself
    point, beyond = _carrot(short, OPEN, lookahead=3.0)
    np.testing.assert_allclose(point, [2.5, 0.0], atol=1e-9)
    assert beyond == pytest.approx(0.0, abs=1e-9)
    # padding (the goal repeated, not valid) changes nothing
    padded = np.concatenate([short, np.repeat(short[-1:], 5, 0)])
    valid = np.arange(len(padded)) < len(short)
    point, beyond = _carrot(padded, OPEN, lookahead=3.0, valid=valid)
    np.testing.assert_allclose(point, [2.5, 0.0], atol=1e-9)
    assert beyond == pytest.approx(0.0, abs=1e-9)
    for xp in (np, jnp):  # a one-point plan: that point
        point, beyond = _carrot([[0.5, 0.2]], OPEN, xp=xp)
        np.testing.assert_allclose(point, [0.5, 0.2], atol=1e-6)
        assert beyond == 0.0


def test_a_return_on_the_way_stops_the_carrot_its_width_short():
    # a wall across at 1.0 m: the farthest point the disc (0.15 m) reaches untouched
    point, beyond = _carrot(_line(0.0, 4.0), _wall_scan(1.0), width=0.15)
    assert point[0] == pytest.approx(0.8) and beyond == pytest.approx(3.2)
    # a plan that turns along the wall, 0.2 m off it: up the wall, as far as in reach
    up = np.stack([np.full(20, 0.8), np.arange(1, 21) * 0.1], -1)
    point, _ = _carrot(np.concatenate([_line(0.0, 0.8), up]), _wall_scan(1.0), width=0.15)
    np.testing.assert_allclose(point, [0.8, 1.2], atol=1e-9)  # 1.44 m away, <= 1.5
    # the same world seen by a robot turned a quarter left: the same carrot
    turned = np.roll(_wall_scan(1.0), -B // 4)
    point, _ = _carrot(_line(0.0, 4.0), turned, yaw=math.pi / 2, width=0.15)
    assert point[0] == pytest.approx(0.8)


def test_a_return_beside_the_way_blocks_by_the_robots_width():
    # one return at +20 degrees, 0.5 m: 0.470 m ahead, 0.171 m to the side
    scan = OPEN.copy()
    scan[B // 2 + 2] = 0.5
    narrow, _ = _carrot(_line(0.0, 4.0), scan, width=0.15)
    wide, _ = _carrot(_line(0.0, 4.0), scan, width=0.2)
    np.testing.assert_allclose(narrow, [1.5, 0.0], atol=1e-9)  # the disc passes it
    # the 0.2 m disc touches it from 0.47 - sqrt(0.2**2 - 0.171**2) = 0.366 m on
    np.testing.assert_allclose(wide, [0.3, 0.0], atol=1e-9)


def test_out_of_sight_plans_fall_back_to_the_line_then_the_nearest_point():
    # a return 0.1 m away at +20 degrees touches the robot's own (0.12 m) disc: nothing
    # is clear for the disc, so the farthest point whose line is free
    scan = OPEN.copy()
    scan[B // 2 + 2] = 0.1
    point, _ = _carrot(_line(0.0, 4.0), scan, width=0.12)
    np.testing.assert_allclose(point, [1.5, 0.0], atol=1e-9)
    # a plan entirely behind a wall 0.3 m away: its nearest point
    point, beyond = _carrot(_line(0.6, 4.0), _wall_scan(0.3))
    np.testing.assert_allclose(point, [0.6, 0.0], atol=1e-9)
    assert beyond == pytest.approx(3.4)


def test_the_way_to_the_carrot_keeps_within_the_deviation_of_the_plan():
    # a plan round a corner the scan does not see (a wall's end edge-on): 1 m ahead, then
    # a quarter left. Unchecked, the carrot is the farthest point within 1.5 m, (1, 1.1);
    # the corner (1, 0) lies y / sqrt(1 + y**2) off the way to (1, y): <= 0.1 for y <= 0.1
    up = np.stack([np.ones(15), np.arange(1, 16) * 0.1], -1)
    corner = np.concatenate([_line(0.0, 1.0), up])
    point, _ = _carrot(corner, OPEN)  # (jax: the parity test below)
    np.testing.assert_allclose(point, [1.0, 1.1], atol=1e-9)
    point, beyond = _carrot(corner, OPEN, dev=0.1)
    np.testing.assert_allclose(point, [1.0, 0.1], atol=1e-9)
    assert beyond == pytest.approx(1.4, abs=1e-9)
    # a robot 0.4 m off a straight plan may head back: the allowance starts at its offset
    # (the plan's points lie at most 0.385 (1 - u) off the way, allowed 0.1 + 0.3 (1 - u);
    # a constant 0.1 m would stop it at (0.2, 0))
    point, _ = _carrot(_line(0.0, 4.0), OPEN, pos=(0.0, -0.4), dev=0.1)
    np.testing.assert_allclose(point, [1.4, 0.0], atol=1e-9)  # the last within 1.5 m


def test_the_carrot_turns_with_the_robot_and_numpy_equals_jax():
    rng = np.random.default_rng(3)
    plan = np.cumsum(rng.uniform(-0.1, 0.1, (60, 2)) + [0.08, 0.0], axis=0)
    for _ in range(5):
        scan = rng.uniform(0.3, 3.5, B)
        pos, yaw = rng.uniform(-0.5, 0.5, 2), rng.uniform(-math.pi, math.pi)
        for dev in (None, 0.1):
            a = _carrot(plan, scan, pos, yaw, 0.15, dev=dev)
            b = _carrot(plan, scan, pos, yaw, 0.15, xp=jnp, dev=dev)
            np.testing.assert_allclose(a[0], b[0], atol=1e-5)
            assert a[1] == pytest.approx(b[1], abs=1e-4)


def test_a_carrot_far_off_the_heading_turns_the_robot_in_place_towards_it():
    action = np.array([[0.4, 0.2], [0.4, 0.2], [0.4, -0.3], [0.1, 0.9]], np.float32)
    bearing = np.array([0.5, 1.2, -2.0, math.pi])  # rad: within 60 degrees, then beyond
    stop = np.array([-1.0, -1.0, -0.5, -1.0])  # the a0 of 0 m/s (min_v 0; reversing)
    want = [[0.4, 0.2], [-1.0, 1.0], [-0.5, -1.0], [-1.0, 1.0]]
    for xp in (np, jnp):
        out = rotate_in_place(xp.asarray(action), xp.asarray(bearing), 60.0, xp.asarray(stop), xp)
        np.testing.assert_allclose(np.asarray(out), want, atol=1e-7)
        assert out.dtype == action.dtype
    never = rotate_in_place(action, bearing, math.inf, stop)
    np.testing.assert_array_equal(never, action)


@pytest.fixture(scope="module")
def corridor_episode():
    """Four corridor episodes of the generalist's env, their plans (the default margin)."""
    from jaxnav.config import SensorConfig, to_dict
    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.plans import initial_worlds, plan_routes
    from jaxnav.eval.rollout import eval_env, static_world
    from jaxnav.eval.suites import get_suite, suite_env

    loaded = load_controller(policy="turtlebot3-generalist")
    suite = get_suite("corridor")
    cfg = suite_env(suite, loaded.env, {"sensors": to_dict(SensorConfig())})
    env, params = eval_env(cfg)
    keys = suite.keys(4, 0)
    spec = RouteSpec()
    points, valid = plan_routes(env, params, keys, spec)
    world, agents = initial_worlds(env, params, keys)
    return env, params, keys, spec, points, valid, static_world(world), agents, loaded


def test_plans_run_from_start_to_goal_clear_of_the_walls(corridor_episode):
    from jaxnav.eval.shortest_path import clearance_field

    env, params, keys, spec, points, valid, world, agents, _ = corridor_episode
    assert points.shape[:2] == (4, 1) and valid.shape == points.shape[:3]
    longer = 0
    for e in range(4):
        pts = points[e, 0][valid[e, 0]]
        np.testing.assert_allclose(pts[0], agents.pos[e, 0], atol=1e-5)
        np.testing.assert_allclose(pts[-1], agents.goal[e, 0], atol=1e-5)
        steps = np.sqrt((np.diff(pts, axis=0) ** 2).sum(-1))
        assert steps.max() <= spec.spacing + 1e-5
        # every point but those joining a crowded start or goal keeps the robot's radius
        one = {k: v[e] for k, v in world.items()}
        field, origin = clearance_field(one, 0.05, inflate=float(agents.radius[e, 0]))
        ij = np.floor((pts[3:-3] - origin) / 0.05).astype(int)
        assert (field[ij[:, 1], ij[:, 0]] > -0.05).all()
        straight = np.linalg.norm(pts[-1] - pts[0])
        longer += steps.sum() > straight + 0.5  # round a wall, through a door
    assert longer >= 1


def test_routed_controller_shows_the_carrot_as_the_runner_does(corridor_episode):
    """The evaluation's routed goal (jax) equals PolicyRunner's (NumPy) on the same scan,
    pose and plan, and differs from the real goal where a wall hides it; both turn in
    place where the carrot lies beyond ``rotate``, and pursue it alike (``pursue``)."""
    from jaxnav.deploy import PolicyRunner, load_policy
    from jaxnav.deploy.route import pursuit_spec
    from jaxnav.eval.controller import routed
    from jaxnav.wrappers import innermost_state

    env, params, keys, spec, points, valid, _, _, _ = corridor_episode
    bare = env.unwrapped
    g = bare.layout.slices["goal"][0]
    policy = load_policy("turtlebot3-generalist")
    runner = PolicyRunner(policy, route=spec, limit_acceleration=False)
    turning = dataclasses.replace(spec, rotate=30.0)
    turner = PolicyRunner(policy, route=turning, limit_acceleration=False)
    max_w = policy.meta["robot"]["max_w"]
    lo, hi = bare.layout.slices["lidar"]
    pursuing = dataclasses.replace(spec, pursue=60.0)
    pursuer = PolicyRunner(policy, route=pursuing, limit_acceleration=False)
    moved = turned = pursued = 0
    for e in range(4):
        obs, state = env.reset(jax.random.split(keys[e])[0], params)
        sim = innermost_state(state)
        seen = routed(lambda k, o, s, p: o[:, g : g + 3], bare, (points[e], valid[e]), spec)
        feats = np.asarray(seen(None, obs, sim, params))[0]
        a = sim.agents
        pose = (float(a.pos[0, 0]), float(a.pos[0, 1]), float(a.theta[0]))
        goal = np.asarray(a.goal[0], float)
        runner.set_plan(points[e, 0][valid[e, 0]])
        turner.set_plan(points[e, 0][valid[e, 0]])
        scan = np.asarray(obs[0, lo:hi]) * params.lidar.max_range
        target = runner._target(scan, pose, goal, runner.builder.goal_in_robot_frame(pose, goal))
        d = math.hypot(*target)
        np.testing.assert_allclose(feats, [d, target[0] / d, target[1] / d], atol=1e-4)
        moved += abs(feats[1] - float(obs[0, g + 1])) > 0.05
        # turning in place beyond 30 degrees: the same decision on both sides
        bearing = math.atan2(target[1], target[0])
        fixed = lambda k, o, s, p: jnp.full((o.shape[0], 2), 0.5)  # noqa: E731
        act = routed(fixed, bare, (points[e], valid[e]), turning)(None, obs, sim, params)
        runner.reset()
        turner.reset()
        cmd, plain = (r.step(scan, pose, (0.0, 0.0), goal) for r in (turner, runner))
        if abs(bearing) > math.radians(30):
            turned += 1
            np.testing.assert_allclose(act[0], [-1.0, math.copysign(1.0, bearing)])
            assert cmd.v == 0.0 and cmd.w == pytest.approx(math.copysign(max_w, bearing))
        else:  # the policy's own command
            np.testing.assert_allclose(act[0], [0.5, 0.5])
            assert (cmd.v, cmd.w) == (plain.v, plain.w)
        # the pursuit arc to the carrot (route.pursue): the evaluation's (jax) is the
        # NumPy rule's on the observation both show the network, and the runner sends it
        rule = pursuit_spec(pursuing, "diff", True)
        act = routed(fixed, bare, (points[e], valid[e]), pursuing)(None, obs, sim, params)
        shown = np.asarray(obs).copy()
        shown[0, g : g + 3] = feats
        want = policy.pursued(shown, np.full((1, 2), 0.5, np.float32), rule)
        np.testing.assert_allclose(act, want, atol=1e-4)
        pursued += not np.allclose(want, 0.5)
        o = PolicyRunner(policy, route=pursuing).builder.build(scan, target, (0.0, 0.0), None)
        sent = policy.command_of(policy.pursued(o[None], policy.act(o)[None], rule)[0])
        pursuer.reset()
        pursuer.set_plan(points[e, 0][valid[e, 0]])
        got = pursuer.step(scan, pose, (0.0, 0.0), goal)
        np.testing.assert_allclose((got.v, got.w), sent, atol=1e-5)
    assert moved >= 1 and 1 <= turned < 4 and pursued >= 1


def test_runner_route_needs_a_plan_that_ends_at_the_goal():
    from jaxnav.deploy import PolicyRunner, load_policy

    policy = load_policy("turtlebot3-generalist")
    plain = PolicyRunner(policy, route=None)
    with pytest.raises(ValueError, match="no route"):
        plain.set_plan(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="'policy' or None"):
        PolicyRunner(policy, route="astar")
    # by default the runner follows a plan as the policy's policy.json says (RESULTS round 19)
    assert policy.route == RouteSpec(clear=0.1, pursue=45.0) == PolicyRunner(policy).route
    runner = PolicyRunner(policy, route=RouteSpec())
    goal_robot = np.array([3.0, 0.0])
    runner.set_plan(np.array([[0.0, 0.0], [0.0, 2.0], [3.0, 2.0]]))  # ends elsewhere
    np.testing.assert_allclose(runner._target(OPEN, (0, 0, 0), (3.0, 0.0), goal_robot), goal_robot)
    runner.set_plan(np.array([[0.0, 0.0], [0.0, 2.0], [3.0, 2.0], [3.0, 0.0]]))
    target = runner._target(OPEN, (0, 0, 0), (3.0, 0.0), goal_robot)
    assert target[1] > 0 and math.hypot(*target) == pytest.approx(7.0, abs=1e-6)  # 1.5 + 5.5
    runner.set_plan(None)
    np.testing.assert_allclose(runner._target(OPEN, (0, 0, 0), (3.0, 0.0), goal_robot), goal_robot)
    multi = load_policy("multirobot-anyn")  # hides the returns beyond its goal
    with pytest.raises(ValueError, match="hides the returns"):
        PolicyRunner(multi, route=RouteSpec())
    assert multi.route is None and PolicyRunner(multi).route is None
    from jaxnav.deploy import PolicyFileError
    from jaxnav.deploy.policy import check_metadata

    with pytest.raises(PolicyFileError, match="route cannot go with observation.hide_beyond_goal"):
        check_metadata({**multi.meta, "route": {}})
    with pytest.raises(PolicyFileError, match="route.look is not a key"):
        check_metadata({**policy.meta, "route": {"look": 1.0}})


def test_eval_cli_route_choices():
    from jaxnav.config import ConfigError
    from jaxnav.eval.cli import with_route
    from jaxnav.eval.controller import load_controller

    dwa = load_controller(baseline="dwa")
    assert with_route(dwa, "off") is dwa
    routed = with_route(dwa, "astar")
    assert routed.route == RouteSpec() and routed.name == "dwa+astar"
    assert with_route(dwa, "astar:2:0.3").name == "dwa+astar:2:0.3"
    assert with_route(routed, "off").route is None
    with pytest.raises(ConfigError, match="astar:LOOKAHEAD"):
        with_route(dwa, "nav2")
    assert with_route(dwa, "policy") is dwa  # a baseline has no route of its own
    gen = load_controller(policy="turtlebot3-generalist")
    own = with_route(gen, "policy")
    shipped = RouteSpec(clear=0.1, pursue=45.0)  # RESULTS round 23
    assert own.route == gen.policy_route == shipped and own.name.endswith("+route")


def test_evaluation_with_a_route_steers_through_the_plan(corridor_episode):
    """``evaluate_suite`` with a route: the plans go into the jitted rollout, and a
    controller that reads its goal from the observation (the greedy baseline) drives
    another way than without them where a wall hides the goal."""
    from jaxnav.config import SensorConfig, to_dict
    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.evaluate import evaluate_suite
    from jaxnav.eval.suites import get_suite

    straight = load_controller(baseline="straight")
    perfect = {"sensors": to_dict(SensorConfig()), "max_steps": 30}
    runs = [
        evaluate_suite(s, get_suite("corridor"), 4, 0, perfect, astar=False, keep_paths=0)
        for s in (straight, dataclasses.replace(straight, route=RouteSpec()))
    ]
    a, b = (r.traj.pos[:, :, 0] for r in runs)
    np.testing.assert_allclose(a[:, 0], b[:, 0])  # the same worlds and starts
    assert np.abs(a - b).max() > 0.2
