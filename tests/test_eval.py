"""jaxnav.eval: suites, rollout on the configured wrapper stack, controllers, failures,
the failure bank and the command line."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.config import ConfigError
from jaxnav.eval.controller import load_controller
from jaxnav.eval.failures import FailureGroup, load_failures, save_failures, select
from jaxnav.eval.periodic import held_out_env, make_periodic_evaluate
from jaxnav.eval.rollout import eval_env, make_rollout
from jaxnav.eval.suites import SUITES, get_suite, suite_env
from jaxnav.wrappers import innermost_state

SMALL = [
    "env.lidar.num_beams=8",
    "env.scenario.max_circles=4",
    "env.scenario.num_circles=[1,4]",
    "env.scenario.max_segments=6",
    "env.max_steps=30",
]


def _cfg(*extra):
    return jaxnav.load_config(None, [*SMALL, *extra])


def test_suite_keys_are_frozen_and_seeded():
    s = get_suite("random-obstacles")
    a, b = np.asarray(s.keys(4)), np.asarray(s.keys(4))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, np.asarray(s.keys(4, seed=1)))
    assert not np.array_equal(a, np.asarray(get_suite("stage1").keys(4)))
    # episode i does not depend on how many episodes are asked for
    assert np.array_equal(np.asarray(s.keys(8))[:4], a)
    assert s.seed == get_suite("random-obstacles").seed  # stable (crc32, not hash())


def test_suite_env_keeps_the_policys_sensors_and_sets_worlds_agents_time():
    policy = _cfg(
        "env.sensors.range_noise=[0.01,0.0]",
        "env.randomize={max_w: [1.0, 2.0]}",
        "env.num_agents=3",
    ).env
    cfg = suite_env(SUITES["circle-6"], policy)
    assert cfg.sensors == policy.sensors and cfg.lidar == policy.lidar
    assert cfg.num_agents == 6 and cfg.scenario.name == "circle-swap" and cfg.randomize == {}
    # 3 x the ring's diameter at the slowest top speed (TurtleBot3 burger: 0.22 m/s)
    assert cfg.max_steps == int(np.ceil(3 * 6.0 / 0.22 / 0.2))
    crossing = suite_env(SUITES["crossing-4"], policy)
    assert crossing.robot.radius == (0.2, 0.8) and crossing.robot.max_v == (0.5, 1.5)
    assert suite_env(SUITES["stage1"], policy, {"max_steps": 7}).max_steps == 7
    with pytest.raises(ConfigError, match="suite: unknown suite 'mazes'"):
        get_suite("mazes")
    with pytest.raises(ConfigError, match="no such pedestrian CSV"):
        get_suite("replay:/nonexistent.csv")


def test_every_suite_builds_its_worlds():
    from jaxnav.sim import NavEnv

    for name, s in SUITES.items():
        cfg = suite_env(s, None)
        NavEnv(cfg, pedestrian_policy=(lambda k, st, p: st.peds.vel) if "crowd" in name else None)


def test_world_of_a_key_does_not_depend_on_the_wrappers():
    clean = _cfg()
    noisy = _cfg(
        "env.sensors.range_noise=[0.05,0.05]",
        "env.sensors.act_latency=[0.2,0.4]",
        "env.sensors.obs_latency=[0.2,0.2]",
        "env.randomize={max_w: [1.0, 2.0]}",
    )
    key = jax.random.PRNGKey(3)
    states = []
    for cfg in (clean, noisy):
        env, params = eval_env(cfg.env)
        _, st = jax.jit(env.reset)(key, params)
        states.append(innermost_state(st))
    a, b = states
    for x, y in zip(
        jax.tree_util.tree_leaves((a.world, a.agents)),
        jax.tree_util.tree_leaves((b.world, b.agents)),
    ):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def _record(cfg, steps=12, worlds=3):
    env, params = eval_env(cfg.env)
    half = jnp.asarray([0.5, 0.0])  # drive forward at a constant command
    act = lambda k, o, s, p: jnp.broadcast_to(half, (o.shape[0], 2))
    run = jax.jit(make_rollout(env, params, act, steps, obs_every=1, states=True))
    return env, run(jax.random.split(jax.random.PRNGKey(0), worlds))


def test_track_columns_join_the_sweep_of_a_policy_with_neighbour_slots():
    from jaxnav.eval.evaluate import TRACK_PERTURBATIONS, perturbed_sensors, robustness_runs

    single = _cfg().env
    multi = dataclasses.replace(
        single, observation=dataclasses.replace(single.observation, num_neighbors=3)
    )
    assert not set(TRACK_PERTURBATIONS) & set(robustness_runs(single))
    runs = robustness_runs(multi)
    assert list(runs)[0] == "clean" and runs["no-tracks"] == ["no-tracks"]
    assert perturbed_sensors(["no-tracks"]).tracks_lost == 1.0
    assert perturbed_sensors(["track-dropout"]).track_dropout == 0.2


def test_each_robustness_perturbation_reaches_what_it_should():
    from jaxnav.eval.evaluate import COMBINED, PERTURBATIONS, perturbed_sensors

    # dropout-inf is dropout read as inf instead of max range: the rest as one compile
    assert perturbed_sensors(["dropout-inf"]).dropout_value == "inf"
    assert set(PERTURBATIONS) - set(COMBINED) == {"dropout-inf"}
    sensors = perturbed_sensors(COMBINED)
    for cfg, on in ((_cfg(), False), (_cfg(), True)):
        if on:
            cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, sensors=sensors))
        env, rec = _record(cfg, steps=6)
        pos, pos0 = np.asarray(rec["pos"]), np.asarray(rec["pos0"])
        agents = rec["state_before"].agents
        # latency (80 ms = 1 step at dt 0.2): the first command arrives a step late
        assert np.allclose(pos[:, 0], pos0) == on
        # drift and mounting offset: drawn into each robot's sensor at reset
        np.testing.assert_allclose(agents.range_scale, 0.97 if on else 1.0)
        np.testing.assert_allclose(agents.lidar_offset, 0.05 if on else 0.0)
        lo, hi = env.unwrapped.layout.slices["lidar"]
        seen = np.asarray(rec["obs"])[..., lo:hi]
        true = np.asarray(rec["state_before"].scans)[..., -1, :] / 3.5
        # dropout reported as max range where the beam had a near return; noise on
        # the beams that returned (none of them is read as inf)
        assert np.isfinite(seen).all()
        assert ((seen == 1.0) & (true < 0.9)).any() == on
        returned = seen < 1.0
        assert (np.abs(seen[returned] - true[returned]).max() > 1e-3) == on
        # odometry noise on the goal distance the policy sees
        g = env.unwrapped.layout.slices["goal"][0]
        dist = np.linalg.norm(np.asarray(agents.goal) - np.asarray(agents.pos), axis=-1)
        assert (np.abs(np.asarray(rec["obs"])[..., g] - dist).max() > 1e-3) == on


def test_periodic_evaluation_runs_the_wrapper_stack():
    # the reproduction: a huge range noise in train.eval_env must change results
    base = jaxnav.load_config(None, SMALL)
    bare = jaxnav.make_env(base.env, wrap=False)[0]
    out = {}
    for name, extra in (
        ("clean", []),
        ("latency", ["train.eval_env={sensors: {act_latency: [4.0, 4.0]}}"]),
    ):
        cfg = jaxnav.load_config(None, [*SMALL, *extra])
        ev, params = held_out_env(cfg, bare)
        from jaxnav.baselines.greedy import greedy_action

        evaluate = make_periodic_evaluate(ev, params, 16, 100)
        out[name] = jax.jit(
            lambda k, ev=ev, evaluate=evaluate: evaluate(
                lambda o: greedy_action(ev.unwrapped, o), k
            )
        )(jax.random.PRNGKey(0))
    # 4 s of latency in a 20 s episode: the robot arrives less often
    assert float(out["latency"]["success"]) < float(out["clean"]["success"])


def test_policy_file_controller_matches_numpy_deploy(tmp_path):
    from jaxnav.algorithms import make_algorithm
    from jaxnav.deploy import load_policy
    from jaxnav.export import export_policy

    for algo_name in ("ppo", "sac"):
        cfg = jaxnav.load_config(None, [*SMALL, f"algo={algo_name}", "network.hidden=[16,16]"])
        env, params = jaxnav.make_env(cfg.env)
        algo = make_algorithm(cfg, env, params)
        actor, stats = algo.policy_params(jax.jit(algo.init)(jax.random.PRNGKey(1)))
        stats = stats.replace(mean=jnp.linspace(-0.3, 0.3, env.obs_size))
        path = export_policy(
            tmp_path / algo_name, actor, stats, True, algo.policy_kind, cfg, env, cfg.algo
        )
        loaded = load_controller(policy=str(path))
        assert loaded.obs_size == env.obs_size and loaded.env == cfg.env
        obs = jax.random.uniform(jax.random.PRNGKey(2), (5, env.obs_size))
        got = np.asarray(loaded.make(env.unwrapped)(None, obs, None, None))
        np.testing.assert_allclose(got, load_policy(path).act(np.asarray(obs)), atol=1e-5)
        np.testing.assert_allclose(got, np.asarray(algo.act(actor, stats, obs)), atol=1e-5)
    # an observation the policy cannot take: one line naming both sizes
    from jaxnav.eval.evaluate import rollout_suite

    wide = suite_env(get_suite("stage1"), loaded.env, {"lidar": {"num_beams": 12}})
    msg = (
        "suite: sac on stage1: the policy expects 17 observation values, the suite.s env builds 21"
    )
    with pytest.raises(ConfigError, match=msg):
        rollout_suite(loaded, wide, get_suite("stage1").keys(2), label="stage1")


def test_load_controller_errors(tmp_path):
    with pytest.raises(ConfigError, match="policy: '.*nope.npz': no such file.*or a run directory"):
        load_controller(policy=str(tmp_path / "nope.npz"))
    with pytest.raises(ConfigError, match="baseline: unknown baseline 'rrt'"):
        load_controller(baseline="rrt")
    (tmp_path / "x.txt").write_text("hi")
    with pytest.raises(ConfigError, match="expected a run directory or a policy .npz"):
        load_controller(policy=str(tmp_path / "x.txt"))
    with pytest.raises(ConfigError, match="not a run directory"):
        load_controller(policy=str(tmp_path))


@pytest.mark.parametrize(
    "overrides",
    [
        ["env.robot.min_v=-0.1"],  # diff drive that reverses: a0 = -1 would back up
        ["env.dynamics=cadrl"],  # holonomic, continuous
        ["env.actions=discrete5"],  # a table row
        ["env.robot.min_v=0.05"],  # a robot that cannot stop: its slowest
    ],
)
def test_stand_baseline_commands_a_standstill(overrides):
    from jaxnav.sim.dynamics import command_from_action, normalized_action

    cfg = jaxnav.load_config(None, ["env.num_agents=2", *overrides])
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    act = load_controller(baseline="stand").make(env)(jax.random.PRNGKey(1), obs, state, params)
    a = state.agents
    cmd = command_from_action(
        normalized_action(act, env.actions, env.table),
        env.kind,
        env.actions,
        a.max_v,
        params.robot.min_v,
        params.robot.max_w,
    )
    want_v = max(cfg.env.robot.min_v or 0.0, 0.0)
    np.testing.assert_allclose(np.asarray(cmd), [[want_v, 0.0]] * 2, atol=1e-6)


def test_failures_round_trip_and_replay_bit_for_bit(tmp_path):
    from jaxnav.eval.evaluate import evaluate_config

    cfg = _cfg().env
    straight = load_controller(baseline="straight")
    keys = get_suite("random-obstacles").keys(12)
    res = evaluate_config(straight, cfg, keys, "small", 1, astar=False)
    bad = np.flatnonzero(~res.traj.success.all(axis=1))
    assert bad.size > 0  # the straight controller runs into pillars
    group = FailureGroup(
        "small",
        1,
        cfg,
        np.asarray(["straight"] * bad.size),
        bad,
        res.keys[bad],
        select(res.initial, bad),
        batch=12,
    )
    path = save_failures(tmp_path / "failures.npz", [group])
    (back,) = load_failures(path)
    assert back.suite == "small" and back.env == cfg and list(back.episode) == list(bad)
    for x, y in zip(
        jax.tree_util.tree_leaves(back.initial), jax.tree_util.tree_leaves(group.initial)
    ):
        np.testing.assert_array_equal(x, y)
    assert back.batch == 12
    again = evaluate_config(
        straight, back.env, np.asarray(back.keys), "replay", 1, astar=False, batch=back.batch
    )
    np.testing.assert_array_equal(again.traj.pos, res.traj.pos[bad])
    np.testing.assert_array_equal(again.traj.collision_kind, res.traj.collision_kind[bad])
    with pytest.raises(ConfigError, match="replay: no such file"):
        load_failures(tmp_path / "missing.npz")


def test_failure_bank_draws_failed_cases(tmp_path):
    from jaxnav.eval.evaluate import evaluate_config

    cfg = _cfg().env
    straight = load_controller(baseline="straight")
    # the same program as the round-trip test's (12 episodes): one compile, cached
    res = evaluate_config(straight, cfg, get_suite("stage2").keys(12), "small", 1, astar=False)
    idx = np.arange(12)
    group = FailureGroup("small", 1, cfg, np.asarray(["s"] * 12), idx, res.keys, res.initial)
    path = save_failures(tmp_path / "bank.npz", [group])
    bank_cfg = dataclasses.replace(
        cfg, scenario=dataclasses.replace(cfg.scenario, failure_bank=str(path), failure_weight=3.0)
    )
    env, params = jaxnav.make_env(bank_cfg, wrap=False)
    _, st = jax.jit(jax.vmap(env.reset, (0, None)))(
        jax.random.split(jax.random.PRNGKey(0), 400), params
    )
    goals = np.asarray(st.agents.goal)[:, 0]
    banked = np.asarray(res.initial[1].goal)[:, 0]
    from_bank = (np.abs(goals[:, None] - banked[None]).max(-1) < 1e-6).any(1)
    assert abs(from_bank.mean() - 0.75) < 0.07  # w / (1 + w) with w = 3
    wrong = dataclasses.replace(bank_cfg, num_agents=2)
    with pytest.raises(ConfigError, match="env.scenario.failure_bank: .* has no case"):
        jaxnav.make_env(wrong, wrap=False)


def test_cli_errors_are_one_line_exit_2(tmp_path):
    for args, msg in (
        (["baseline=straight", "suite=mazes"], "error: suite: unknown suite 'mazes'"),
        (
            ["policy=/nope/policy.npz", "suite=stage1"],
            "error: policy: '/nope/policy.npz': no such file",
        ),
        (["baseline=straight", "suite=stage1", "episodes=0"], "error: episodes: must be >= 1"),
        (
            ["baseline=straight", "suite=stage1", "episodes=ten"],
            "error: episodes: expected an integer",
        ),
        (["baseline=straight", "suite=stage1", "colour=red"], "error: colour: unknown option"),
        (
            ["baseline=straight", "suite=stage4", "ceiling=yes"],
            "error: ceiling: expected true or false",
        ),
        (
            ["baseline=straight", "suite=stage4", "dodge=fast"],
            "error: dodge: expected on, off or HORIZON",
        ),
        (
            ["baseline=straight", "suite=stage4", "dodge=on,speed=1"],
            "error: dodge: dodge.speed is not a key",
        ),
    ):
        from jaxnav.eval.cli import main

        with pytest.raises(ConfigError) as e:
            main(args)
        assert f"error: {e.value}".startswith(msg), (args, str(e.value))
    proc = subprocess.run(
        [sys.executable, "-m", "jaxnav.eval", "baseline=straight", "suite=mazes"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_cli_end_to_end(tmp_path):
    from jaxnav.eval.cli import main

    out = tmp_path / "ev"
    assert (
        main(
            [
                "baseline=straight",
                "suite=stage2",
                "episodes=8",
                f"out={out}",
                "gif=1",
                "env.lidar.num_beams=8",
            ]
        )
        == 0
    )
    data = json.loads((out / "eval.json").read_text())
    (rec,) = data["results"]
    assert (
        rec["suite"] == "stage2" and rec["episodes"] == 8 and rec["env"]["lidar"]["num_beams"] == 8
    )
    agg = rec["aggregate"]
    assert (
        abs(agg["success"]["mean"] + agg["collision"]["mean"] + agg["timeout"]["mean"] - 1) < 1e-6
    )
    assert len(rec["per_episode"]["success"]) == 8
    report = (out / "report.md").read_text()
    assert "| straight | stage2 |" in report and "comparison.png" in report
    for f in ("comparison.png", "traj_straight_stage2.png", "episode_straight_stage2_0.gif"):
        assert (out / f).stat().st_size > 1000
    if (out / "failures.npz").exists():
        (g,) = load_failures(out / "failures.npz")
        assert g.suite == "stage2" and g.size == int(
            8 - np.sum(np.asarray(rec["per_episode"]["success"]) > 0.5)
        )
