"""A policy's suites with the lidar returns beyond its goal hidden, closed loop
(benchmarks/RESULTS.md, "Pretrained policies", round 10).

    python benchmarks/hide_beyond_goal.py --policy multirobot-anyn \
        --suites crossing-1,crossing-2,crossing-4

Plays each suite twice (perfect sensors, deterministic policy, ``--episodes`` episodes):
as the policy is, and with every observation edited before the policy reads it. The
edit: each beam within ``--cone`` degrees of the goal bearing that reads farther than
the goal distance plus the robot's own radius is set to max range, in every stacked
frame. What lies beyond the goal cannot be hit on the way to it; the rest of the scan
and everything else in the observation are kept. Prints success, collision, timeout and
``no_progress`` per suite for both.

The stall probe (``stall_probe.py``) found the shipped multi-robot policy standing still
in front of goals that lie toward its nearest return; this measures what hiding those
returns does over whole episodes. It is a probe of the trained weights, not a deploy
option: the NumPy runner and ONNX export do not apply it.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
from policy_probe import played_suites, probe_args

from jaxnav.deploy import ObservationBuilder, load_policy
from jaxnav.deploy.resolve import resolve_policy
from jaxnav.eval.controller import Loaded, load_controller

COLUMNS = ("success", "collision", "timeout", "no_progress")


def hiding(loaded: Loaded, meta: dict, cone_deg: float) -> Loaded:
    """``loaded`` with each observation's returns beyond the goal hidden (module
    docstring); ``meta`` the policy.json of the same policy."""
    s = meta["observation"]["slices"]
    builder = ObservationBuilder(meta)
    beams = jnp.asarray(builder.beam_angles, jnp.float32)  # (K,) rad, robot frame
    l0, l1 = s["lidar"]
    g0, r0 = s["goal"][0], s["self"][0]  # distance, cos, sin; own radius, top speed
    frames = (l1 - l0) // beams.shape[0]
    half = jnp.deg2rad(cone_deg)

    def edit(obs):  # (N, D)
        bearing = jnp.arctan2(obs[:, g0 + 2], obs[:, g0 + 1])
        off = jnp.angle(jnp.exp(1j * (beams[None] - bearing[:, None])))  # (N, K)
        lidar = obs[:, l0:l1].reshape(obs.shape[0], frames, -1)  # range / max range
        beyond = lidar * builder.max_range > (obs[:, g0] + obs[:, r0])[:, None, None]
        lidar = jnp.where((jnp.abs(off) < half)[:, None] & beyond, 1.0, lidar)
        return obs.at[:, l0:l1].set(lidar.reshape(obs.shape[0], -1))

    def make(env):
        act = loaded.make(env)
        return lambda key, obs, state, params: act(key, edit(obs), state, params)

    return dataclasses.replace(loaded, name=f"{loaded.name}, beyond goal hidden", make=make)


def main() -> None:
    args = probe_args(__doc__, "crossing-1,crossing-2,crossing-4", 100, cone=45.0)
    loaded = load_controller(policy=args.policy)
    meta = load_policy(resolve_policy(args.policy)).meta
    print(f"{'controller':<42} {'suite':<12} " + " ".join(f"{c:>11}" for c in COLUMNS))
    for ctl in (loaded, hiding(loaded, meta, args.cone)):
        for res in played_suites(ctl, args):
            a = res.aggregate
            cells = " ".join(f"{a[c]['mean']:>11.3f}" for c in COLUMNS)
            print(f"{ctl.name:<42} {res.suite:<12} {cells}", flush=True)


if __name__ == "__main__":
    main()
