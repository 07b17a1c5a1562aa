"""Render a rollout of one world as a GIF (and a PNG of its last frame).

    python scripts/render_rollout.py config=configs/ppo.yaml out=rollout.gif \
        [policy=greedy|random] [steps=200] [seed=0] [section.key=value ...]
    python scripts/render_rollout.py failures=evals/.../failures.npz case=K \
        [controller=RUN_DIR|policy.npz|baseline:NAME] out=case.gif

The second form replays failed case K (counted over the file's suites in order) of a
``python -m jaxnav.eval`` run, bit for bit, with the controller that failed it (default
``baseline:straight``; name the same policy the evaluation ran).
"""

from __future__ import annotations

from pathlib import Path

from jaxnav.cli import int_option, run_main, split_args
from jaxnav.config import ConfigError


def render_failure(opts: dict) -> int:
    """Replay one case of a failures file and save it as a GIF (and a PNG of the paths)."""
    import numpy as np

    from jaxnav.eval.controller import load_controller
    from jaxnav.eval.evaluate import evaluate_config
    from jaxnav.eval.failures import load_failures
    from jaxnav.eval.pictures import plot_trajectories, save_gif

    groups = load_failures(opts["failures"], "failures")
    k = int_option(opts, "case")
    total = sum(g.size for g in groups)
    if not 0 <= k < total:
        raise ConfigError("case", f"must be in [0, {total}) for {opts['failures']}")
    for g in groups:
        if k < g.size:
            break
        k -= g.size
    name = opts["controller"]
    kind, _, value = name.partition(":") if name.startswith("baseline:") else ("policy", "", name)
    loaded = load_controller(**{kind: value})
    res = evaluate_config(
        loaded, g.env, np.asarray(g.keys[k : k + 1]), g.suite, astar=False, batch=g.batch
    )
    out = Path(opts["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    title = f"{loaded.name} on {g.suite}, episode {int(g.episode[k])}"
    save_gif(res.traj, 0, out, title=title)
    plot_trajectories(res.traj, out.with_suffix(".png"), [0], title=title)
    print(
        f"wrote {out} and {out.with_suffix('.png')}: success={res.traj.success[0].tolist()} "
        f"collision_kind={res.traj.collision_kind[0].tolist()}"
    )
    return 0


def main(argv: list[str]) -> int:
    opts, overrides = split_args(
        argv,
        {
            "config": "ppo.yaml",
            "out": "rollout.gif",
            "policy": "greedy",
            "steps": "",
            "seed": "0",
            "failures": "",
            "case": "0",
            "controller": "baseline:straight",
        },
    )
    if opts["failures"]:
        if overrides:
            raise ConfigError(overrides[0].split("=")[0], "a failure case replays its own config")
        return render_failure(opts)
    if opts["policy"] not in ("greedy", "random"):
        raise ConfigError("policy", "choose greedy or random")
    import jax

    import jaxnav
    from jaxnav.baselines import greedy_action
    from jaxnav.render import rollout, save_gif, save_png

    cfg = jaxnav.load_config(opts["config"], overrides)
    # One episode, no autoreset, so the animation ends where the episode does.
    env, params = jaxnav.make_env(cfg.env, wrap=False)
    steps = int_option(opts, "steps") if opts["steps"] else cfg.env.max_steps
    if opts["policy"] == "greedy" and env.actions == "continuous":
        policy = lambda k, obs: greedy_action(env, obs)
    elif env.actions == "continuous":
        policy = lambda k, obs: jax.random.uniform(k, (env.num_agents, 2), minval=-1, maxval=1)
    else:
        policy = lambda k, obs: jax.random.randint(k, (env.num_agents,), 0, env.num_actions)
    states, infos = rollout(
        env, params, policy, jax.random.PRNGKey(int_option(opts, "seed")), steps
    )
    out = Path(opts["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    save_gif(out, env, params, states)
    save_png(out.with_suffix(".png"), env, params, states)
    a = jax.tree_util.tree_map(lambda x: x[-1], states.agents)
    print(
        f"wrote {out} and {out.with_suffix('.png')}: success={a.success.tolist()} "
        f"collision_kind={a.collision.tolist()}"
    )
    return 0


if __name__ == "__main__":
    run_main(main)
