"""Render a rollout of one world as a GIF (and a PNG of its last frame).

    python scripts/render_rollout.py config=configs/ppo.yaml out=rollout.gif \
        [policy=greedy|random] [steps=200] [seed=0] [section.key=value ...]
"""

from __future__ import annotations

from pathlib import Path

from jaxnav.cli import int_option, run_main, split_args
from jaxnav.config import ConfigError


def main(argv: list[str]) -> int:
    opts, overrides = split_args(
        argv,
        {"config": "ppo.yaml", "out": "rollout.gif", "policy": "greedy", "steps": "", "seed": "0"},
    )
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
