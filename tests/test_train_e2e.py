"""The harness end to end on the smoke config: train -> checkpoint -> resume -> export ->
NumPy parity; interruption; damaged checkpoints; bad command lines."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav.algorithms.ppo.train import PPO
from jaxnav.checkpoint import MARKER, CheckpointDir
from jaxnav.deploy import PolicyFileError, load_policy
from jaxnav.runner import run_training
from jaxnav.train_log import ROLLING_KEYS, rolling_values

ROOT = Path(__file__).resolve().parents[1]


def _cfg(run_dir, *extra):
    # a constant learning rate: the annealing schedule depends on total_steps, which the
    # resume test changes between the two halves
    return jaxnav.load_config(
        "smoke.yaml", [f"train.run_dir={run_dir}", "ppo.anneal_lr=false", *extra]
    )


def _train_rows(run_dir):
    rows = [json.loads(x) for x in (Path(run_dir) / "metrics.jsonl").read_text().splitlines()]
    return [r for r in rows if r["kind"] == "train"]


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("full")
    assert run_training(_cfg(run), run) == 0
    return run


def test_run_dir_contents(full_run):
    for name in (
        "config.yaml",
        "metrics.jsonl",
        "learning_curves.png",
        "policy.npz",
        "policy.json",
        "policy_best.npz",
    ):
        assert (full_run / name).exists(), name
    assert jaxnav.load_config(full_run / "config.yaml") == _cfg(full_run)
    rows = _train_rows(full_run)
    assert [r["update"] for r in rows] == [1, 2, 3, 4]
    assert all(k in rows[0] for k in ("reward/progress", "loss", "sps", "env_steps"))
    # rolling episode means, the same as computed afresh from the per-update rows
    assert [{k: r[k] for k in ROLLING_KEYS} for r in rows] == rolling_values(rows)
    evals = [
        json.loads(x)
        for x in (full_run / "metrics.jsonl").read_text().splitlines()
        if '"eval"' in x
    ]
    assert evals and 0.0 <= evals[-1]["eval/success"] <= 1.0
    assert len(CheckpointDir(full_run / "checkpoints", 3).steps()) >= 1


def test_resume_reproduces_the_uninterrupted_run(full_run, tmp_path):
    run = tmp_path / "half"
    assert run_training(_cfg(run, "train.total_steps=256"), run) == 0
    assert (
        run_training(_cfg(run, "train.total_steps=512", "train.resume=true"), run, resume=True) == 0
    )
    a, b = _train_rows(full_run), _train_rows(run)
    assert [r["update"] for r in b] == [1, 2, 3, 4]
    for ra, rb in zip(a, b):
        assert ra["loss"] == rb["loss"] and ra["return"] == rb["return"]
        # the rolling window was rebuilt from the kept rows (smoke episodes finish in
        # update 2, before the resume)
        assert all(ra[k] == rb[k] for k in ROLLING_KEYS)
    pa, pb = load_policy(full_run / "policy.npz"), load_policy(run / "policy.npz")
    for k in pa.w:
        np.testing.assert_array_equal(pa.w[k], pb.w[k])


def test_numpy_policy_matches_jax(full_run):
    cfg = _cfg(full_run)
    env, params = jaxnav.make_env(cfg.env)
    ppo = PPO(cfg, env, params)
    template = jax.tree_util.tree_map(lambda x: x[None], jax.jit(ppo.init)(jax.random.PRNGKey(0)))
    _, state, _ = CheckpointDir(full_run / "checkpoints", 3).restore_latest(template)
    state = jax.tree_util.tree_map(lambda x: x[0], state)
    obs = np.random.default_rng(0).normal(size=(64, env.obs_size)).astype(np.float32)
    want = np.asarray(ppo.act(state.params["actor"], state.obs_stats, jnp.asarray(obs)))
    got = load_policy(full_run / "policy.npz").act(obs)
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert load_policy(full_run / "policy.npz").act(obs[0]).shape == (2,)


def test_tampered_policy_rejected(full_run, tmp_path):
    import shutil

    for f in ("policy.npz", "policy.json"):
        shutil.copy(full_run / f, tmp_path / f)
    w = dict(np.load(tmp_path / "policy.npz"))
    w["obs_mean"] = w["obs_mean"] + 1.0
    np.savez(tmp_path / "policy.npz", **w)
    with pytest.raises(PolicyFileError, match="sha256"):
        load_policy(tmp_path / "policy.npz")


def test_export_can_switch_hide_beyond_goal_on_for_the_same_weights(full_run, tmp_path):
    from jaxnav.config import ConfigError
    from jaxnav.deploy.open_space import OpenSpaceSpec
    from jaxnav.export import main as export_main

    assert export_main([f"run_dir={full_run}", f"out={tmp_path}", "hide_beyond_goal=45"]) == 0
    meta = load_policy(tmp_path / "policy.npz").meta
    assert meta["observation"]["hide_beyond_goal"] == 45.0
    assert meta["env"]["observation"]["hide_beyond_goal"] == 45.0
    assert meta["sha256"] == load_policy(full_run / "policy.npz").meta["sha256"]
    with pytest.raises(ConfigError) as e:
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "hide_beyond_goal=200"])
    assert e.value.key == "hide_beyond_goal"
    with pytest.raises(ConfigError, match="holonomic") as e:  # a diff-drive run
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "velocity_filter=on"])
    assert e.value.key == "velocity_filter"
    with pytest.raises(ConfigError, match="holonomic") as e:
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "goal_frame=30"])
    assert e.value.key == "goal_frame"
    with pytest.raises(ConfigError, match="expected off or a bearing"):
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "goal_frame=inf"])
    # a diff drive's open-space rule is the pursuit arc (RESULTS round 23), without detours
    assert export_main([f"run_dir={full_run}", f"out={tmp_path}", "open_space=on"]) == 0
    assert load_policy(tmp_path / "policy.npz").open_space == OpenSpaceSpec()
    with pytest.raises(ConfigError, match="detour must be 0") as e:
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "open_space=3:0.2:30"])
    assert e.value.key == "open_space"
    with pytest.raises(ConfigError, match=r"expected off, on or HORIZON\[:MARGIN"):
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "open_space=wide"])
    with pytest.raises(ConfigError, match="HORIZON:MARGIN:WALL_HORIZON") as e:
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "velocity_filter=1:0.1"])
    assert e.value.key == "velocity_filter"
    # the route setting a plan is followed with travels in policy.json
    from jaxnav.deploy import RouteSpec

    assert (
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "route=astar:1.5:0.2:0.1:60:inf:45"])
        == 0
    )
    policy = load_policy(tmp_path / "policy.npz")
    assert policy.meta["route"] == {
        "lookahead": 1.5,
        "inflate": 0.2,
        "clear": 0.1,
        "spacing": 0.1,
        "rotate": 60.0,
        "pursue": 45.0,
    }
    assert policy.route == RouteSpec(clear=0.1, rotate=60.0, pursue=45.0)
    assert "open_space" not in policy.meta  # each export writes only the sections it is given
    with pytest.raises(ConfigError, match="astar:LOOKAHEAD") as e:
        export_main([f"run_dir={full_run}", f"out={tmp_path}", "route=nav2"])
    assert e.value.key == "route"
    with pytest.raises(ConfigError, match="beyond the carrot") as e:
        export_main(
            [f"run_dir={full_run}", f"out={tmp_path}", "route=astar", "hide_beyond_goal=45"]
        )
    assert e.value.key == "route"


def test_damaged_and_half_written_checkpoints_are_skipped(tmp_path):
    ck = CheckpointDir(tmp_path, keep=5)
    tree = {"a": jnp.arange(3.0), "b": {"c": jnp.ones((2, 2))}}
    ck.save(1, tree, {"updates": 1})
    ck.save(2, jax.tree_util.tree_map(lambda x: x * 2, tree), {"updates": 2})
    # a snapshot killed mid-write: no marker, still named .partial
    (tmp_path / "step_000000000003.partial" / "state").mkdir(parents=True)
    # and one truncated after commit: its array data is gone
    for f in (ck.path(2) / "state").rglob("*"):
        if f.is_file() and "metadata" not in f.name:
            f.write_bytes(b"")
    assert ck.steps() == [1, 2]
    step, state, meta = ck.restore_latest(tree)
    assert step == 1 and meta["updates"] == 1
    np.testing.assert_array_equal(np.asarray(state["a"]), [0.0, 1.0, 2.0])
    ck.save(4, tree, {})
    assert not list(tmp_path.glob("*.partial")) and (ck.path(4) / MARKER).exists()


def _cli(*args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "jaxnav.train", *args],
        capture_output=True,
        text=True,
        cwd=kw.get("cwd", ROOT),
        timeout=300,
    )


@pytest.mark.parametrize(
    "args,needle",
    [
        (["config=smoke.yaml", "ppo.num_minibatches=3"], "ppo.num_minibatches: must divide"),
        (["config=smoke.yaml", "ppo.lr=1"], "ppo.lr: unknown key"),
        (["config=smoke.yaml", "train.total_steps=-5"], "train.total_steps: must be >= 1"),
        (["config=nope.yaml"], "no such file"),
        (["smoke.yaml"], "arguments look like key=value"),
    ],
)
def test_bad_command_lines_exit_2_with_one_line(args, needle):
    proc = _cli(*args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr


def test_existing_run_dir_is_not_overwritten(full_run):
    proc = _cli("config=smoke.yaml", f"train.run_dir={full_run}")
    assert proc.returncode == 2 and "train.resume=true" in proc.stderr


def test_sigint_saves_a_checkpoint_and_resume_continues(tmp_path):
    run = tmp_path / "int"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "jaxnav.train",
            "config=smoke.yaml",
            f"train.run_dir={run}",
            "train.total_steps=100000000",
            "train.checkpoint_every=100000000",
            # a constant learning rate, as in _cfg: the annealed one bakes total_steps into
            # the programs, so each run here would compile its own (not the cached ones)
            "ppo.anneal_lr=false",
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    deadline = time.time() + 240
    while time.time() < deadline:
        m = run / "metrics.jsonl"
        if m.exists() and m.read_text().count("\n") >= 2:
            break
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, out
    assert "train.resume=true" in out
    steps = CheckpointDir(run / "checkpoints", 3).steps()
    assert steps, out
    # the interrupted run's policy is exported, loadable without the trainer
    from jaxnav.deploy import load_policy

    assert load_policy(run / "policy.npz").meta["algorithm"] == "ppo"
    (run / "policy.npz").unlink()
    # the bare-name config resolves from any directory; resume picks the saved config
    again = _cli(
        f"train.run_dir={run}",
        "train.resume=true",
        f"train.total_steps={steps[-1] + 256}",
        "ppo.anneal_lr=false",
        cwd=tmp_path,
    )
    assert again.returncode == 0, again.stdout + again.stderr
    assert "resumed" in again.stdout
    assert (run / "policy.npz").exists()


def test_non_finite_training_stops_naming_the_update(tmp_path, capsys):
    run = tmp_path / "nan"
    cfg = _cfg(run, "ppo.learning_rate=1e30", "ppo.max_grad_norm=1e30")
    assert run_training(cfg, run) == 1
    assert "non-finite loss or parameters at update 1" in capsys.readouterr().out
    assert not (run / "policy.npz").exists() and not CheckpointDir(run / "checkpoints", 1).steps()


def test_two_seeds_train_at_once_and_differ(tmp_path):
    # train.num_seeds vmaps the chunk: the batched autoreset's while_loop runs batched too
    run = tmp_path / "seeds"
    cfg = _cfg(run, "train.num_seeds=2", "train.total_steps=256", "env.max_steps=10")
    assert run_training(cfg, run) == 0
    rows = _train_rows(run)
    assert {r["seed"] for r in rows} == {0, 1}
    last = {r["seed"]: r for r in rows}
    assert last[0]["episodes"] > 0 and last[1]["episodes"] > 0  # worlds did reset
    assert last[0]["return"] != last[1]["return"]
