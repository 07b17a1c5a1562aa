"""The shipped pretrained policies (jaxnav/policies): files intact, names resolve
everywhere a policy is taken, and a short evaluation still gives what each model card
recorded (a simulator change that breaks a shipped policy fails here)."""

from __future__ import annotations

import hashlib

import pytest

from jaxnav import policies
from jaxnav.deploy import load_policy, resolve_policy

NAMES = policies.names()
CHECKS = [(n, c) for n in NAMES for c in policies.card(n)["check"]]


@pytest.mark.parametrize("name", NAMES)
def test_shipped_files_match_card(name):
    card = policies.card(name)
    folder = policies.policy_path(name).parent
    assert {"policy.npz", "policy.json", "config.yaml"} <= set(card["sha256"])
    for file, digest in card["sha256"].items():
        assert hashlib.sha256((folder / file).read_bytes()).hexdigest() == digest, file
    assert (folder / "MODEL_CARD.md").read_text().startswith("# ")
    policy = load_policy(name)  # by name; checks the weights' own sha256 too
    assert policy.obs_dim == policy.meta["observation"]["size"]
    assert resolve_policy(name) == folder / "policy.npz"


@pytest.mark.parametrize("name", NAMES)
def test_gym_env_of_a_policy(name):
    """``NavGymEnv(name)``: the worlds the policy trained in, its observation size."""
    pytest.importorskip("gymnasium")
    from jaxnav.gym import NavGymEnv

    meta = load_policy(name).meta
    if meta["env"]["num_agents"] != 1:
        pytest.skip("the gymnasium envs drive one robot")
    env = NavGymEnv(name)
    assert env.observation_space.shape == (meta["observation"]["size"],)


@pytest.mark.parametrize(("name", "check"), CHECKS, ids=[f"{n}-{c['suite']}" for n, c in CHECKS])
def test_short_check_within_card_interval(name, check):
    from jaxnav.policies.check import short_check, tolerance

    now = short_check(name, check["suite"], check["episodes"])
    tol = tolerance(check)
    assert abs(now["success"] - check["success"]) <= tol, (now, check)
    assert abs(now["collision"] - check["collision"]) <= tol, (now, check)
    assert check["ci_low"] <= now["success"] <= check["ci_high"], (now, check)


def test_unknown_name_is_one_line():
    with pytest.raises(KeyError, match="shipped: "):
        policies.policy_path("no-such-policy")


@pytest.mark.parametrize("name", NAMES)
def test_lds01_scan_drives_towards_the_goal(name):
    """Deployed as on a TurtleBot3: an LDS-01 LaserScan (360 beams from 0 rad, 0.12-3.5 m)
    resampled by the deploy adapter, open space around. The policy drives forward to a
    goal ahead and turns towards one on either side."""
    import math

    import numpy as np

    from jaxnav.deploy import PolicyRunner

    policy = load_policy(name)
    if policy.meta["env"]["num_agents"] != 1 or policy.meta["env"]["dynamics"] == "cadrl":
        pytest.skip("a differential-drive single-robot policy")
    runner = PolicyRunner(policy)
    ranges = np.full(360, np.inf)  # nothing within 3.5 m (REP 117: +inf)
    commands = {}
    for side, goal in (("ahead", (2.0, 0.0)), ("left", (0.0, 2.0)), ("right", (0.0, -2.0))):
        runner.reset()
        scan = runner.scan(ranges, 0.0, 2 * math.pi / 360, 0.12, 3.5)
        commands[side] = runner.step(scan, (0.0, 0.0, 0.0), (0.0, 0.0), goal)
    # (not |w| small for the goal ahead: the policy's angular commands chatter, the
    # model card's known failure modes say why)
    assert commands["ahead"].v > 0.05, commands
    assert commands["left"].w > 0.2 and commands["right"].w < -0.2, commands
