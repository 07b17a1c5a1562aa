import subprocess
import sys
from pathlib import Path

import pytest

import jaxnav
from jaxnav.config import CONFIG_DIR, ConfigError, load_config, save_config


def test_every_shipped_config_loads_and_builds():
    files = sorted(CONFIG_DIR.glob("*.yaml"))
    assert files
    for f in files:
        cfg = load_config(f)
        env, params = jaxnav.make_env(cfg.env, wrap=False)
        assert env.obs_size > 0


def test_overrides_and_types():
    cfg = load_config(
        "ppo.yaml",
        [
            "env.num_agents=4",
            "env.lidar.num_beams=64",
            "env.robot.radius=[0.2,0.8]",
            "env.robot.max_v=0.5",
            "env.reward.weights={step: -0.01}",
        ],
    )
    assert cfg.env.num_agents == 4 and cfg.env.lidar.num_beams == 64
    assert cfg.env.robot.radius == (0.2, 0.8) and cfg.env.robot.max_v == (0.5, 0.5)
    assert cfg.env.reward.weights == {"step": -0.01}
    assert isinstance(cfg.env.lidar.max_range, float)
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.env.num_agents = 3  # frozen


@pytest.mark.parametrize(
    "override,key",
    [
        ("env.num_agnts=2", "env.num_agnts"),
        ("env.lidar.num_beams=abc", "env.lidar.num_beams"),
        ("env.lidar.num_beams=0", "env.lidar.num_beams"),
        ("env.lidar.num_beams=2.5", "env.lidar.num_beams"),
        ("env.robot.radius=-0.1", "env.robot.radius"),
        ("env.dynamics=roomba", "env.dynamics"),
        ("env.autoreset=maybe", "env.autoreset"),
        ("env.scenario.num_circles=[0,20]", "env.scenario.num_circles"),
        ("env.reward.weights={speed: 1}", "env.reward.weights.speed"),
        ("env.lidar.min_range=9", "env.lidar.min_range"),
        ("env.observation.hide_beyond_goal=200", "env.observation.hide_beyond_goal"),
        ("env.observation.neighbor_kind=true", "env.observation.neighbor_kind"),
        ("env.observation.neighbor_kind=maybe", "env.observation.neighbor_kind"),
        ("env.scenario.pedestrian_margin=-0.1", "env.scenario.pedestrian_margin"),
    ],
)
def test_bad_values_name_the_key(override, key):
    with pytest.raises(ConfigError) as e:
        load_config("ppo.yaml", [override])
    assert e.value.key == key


def test_bare_name_resolves_to_shipped_config(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_config("ppo.yaml").env.num_agents == 1
    assert load_config("ppo").env.num_agents == 1
    with pytest.raises(ConfigError, match="no such file"):
        load_config("nope.yaml")


def test_save_round_trip(tmp_path):
    cfg = load_config("ppo.yaml", ["env.robot.max_w=2.0", "env.reward.weights={step: -0.1}"])
    save_config(cfg, tmp_path / "config.yaml")
    assert load_config(tmp_path / "config.yaml") == cfg


def test_cli_bad_override_exit_2_one_line(tmp_path):
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [
            sys.executable,
            str(root / "scripts/render_rollout.py"),
            "env.lidar.num_beams=zero",
            f"out={tmp_path}/x.gif",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("error: env.lidar.num_beams: expected an integer, got 'zero'")


def test_eval_env_merges_onto_env_and_checks_spaces():
    from jaxnav.eval.periodic import held_out_env
    from jaxnav.sim import NavEnv

    cfg = load_config("ppo_circle_swap.yaml")
    assert (cfg.env.num_agents, cfg.env.scenario.name) == (4, "crossings")
    ev = cfg.eval_env_config()
    assert (ev.num_agents, ev.scenario.name, ev.scenario.swap_radius) == (6, "circle-swap", 3.0)
    assert ev.lidar == cfg.env.lidar and ev.scenario.arena == cfg.env.scenario.arena
    env = NavEnv(cfg.env)
    other, params = held_out_env(cfg, env)
    assert other.num_agents == 6 and other.obs_size == env.obs_size
    with pytest.raises(ConfigError, match="train.eval_env.bogus"):
        load_config("ppo_circle_swap.yaml", ["train.eval_env.bogus=1"])
    for bad, key in (
        ("train.eval_env.scenario.name=mazes", "train.eval_env.scenario.name"),
        ("train.eval_env.lidar.num_beams=8", "train.eval_env: observation size"),
    ):
        with pytest.raises(ConfigError, match=key):
            held_out_env(load_config("ppo_circle_swap.yaml", [bad]), env)


def test_disc_action_bound_needs_a_holonomic_robot():
    assert load_config("ppo.yaml", ["env.dynamics=cadrl", "ppo.action_bound=disc"])
    with pytest.raises(ConfigError, match="ppo.action_bound: disc needs continuous actions"):
        load_config("ppo.yaml", ["ppo.action_bound=disc"])  # TurtleBot3: differential drive
    with pytest.raises(ConfigError, match="ppo.action_bound: disc needs"):
        load_config(
            "ppo.yaml", ["env.dynamics=cadrl", "env.actions=discrete5", "ppo.action_bound=disc"]
        )
    with pytest.raises(ConfigError, match="action_bound: choose box or disc"):
        load_config("ppo.yaml", ["ppo.action_bound=circle"])


def test_empty_assignment_is_the_empty_string():
    # `train.compile_cache=` (or ="" after the shell strips the quotes) disables the cache
    assert load_config("ppo.yaml", ["train.compile_cache="]).train.compile_cache == ""
