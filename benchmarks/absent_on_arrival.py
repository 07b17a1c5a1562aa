"""Multi-robot suites as they are and with each robot taken out of the world once it
arrives (no lidar return, no neighbour slot, no collision): does a robot that stalls
near its goal stall because of the robots parked at theirs? (RESULTS "Round 8".)

    python benchmarks/absent_on_arrival.py --policy multirobot-anyn --suites crossing-2,crossing-4

Perfect sensors, the deterministic policy, ``--episodes`` episodes per suite; rates per
robot present at the start. The arrived robot is removed after the step it arrives in.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
from policy_probe import probe_args

from jaxnav.config import SensorConfig
from jaxnav.eval.controller import load_controller
from jaxnav.eval.rollout import eval_env, make_rollout
from jaxnav.eval.suites import get_suite, suite_env
from jaxnav.wrappers.base import innermost_state, replace_innermost


class AbsentOnArrival:
    """An eval env whose arrived robots leave the world (``Agents.present`` cleared)."""

    def __init__(self, env):
        self._env = env

    def __getattr__(self, name):
        return getattr(self._env, name)

    def step(self, key, state, action, params):
        obs, state, reward, term, trunc, info = self._env.step(key, state, action, params)
        inner = innermost_state(state)
        a = inner.agents
        gone = inner.replace(agents=a.replace(present=a.present & ~a.success))
        return obs, replace_innermost(state, gone), reward, term, trunc, info


def main() -> None:
    args = probe_args(__doc__, "crossing-2,crossing-4", 100)
    loaded = load_controller(policy=args.policy)
    for name in args.suites.split(","):
        suite = get_suite(name)
        cfg = dataclasses.replace(suite_env(suite, loaded.env), sensors=SensorConfig())
        for label, wrap in (("as is", None), ("arrived absent", AbsentOnArrival)):
            env, params = eval_env(cfg)
            env = wrap(env) if wrap else env
            run = make_rollout(
                env, params, loaded.make(env.unwrapped), cfg.max_steps, trajectories=False
            )
            rec = jax.device_get(jax.jit(run)(suite.keys(args.episodes)))
            present = np.asarray(rec["initial"][1].present)  # at the start
            success = np.asarray(rec["success"])[present]
            collision = (np.asarray(rec["collision_kind"]) != 0)[present]
            print(
                f"{name:12s} {label:15s} success {success.mean():.3f} collision "
                f"{collision.mean():.3f} timeout {(~success & ~collision).mean():.3f} "
                f"({success.size} robot-episodes)"
            )


if __name__ == "__main__":
    main()
