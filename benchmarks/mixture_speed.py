"""What a world mixture costs: env-steps/s of a mixed config against single-scenario ones.

    python benchmarks/mixture_speed.py                       # sac_mix.yaml vs sac.yaml
    python benchmarks/mixture_speed.py --json benchmarks/out/mixture_speed.json

Rows, each with compile time apart from the steady state (median of ``--repeats``):

* ``sim``: the training wrapper stack (episode statistics + batched autoreset) under
  random actions, ``--worlds`` worlds, ``--steps`` steps per call: where resets (every
  entry's generator, under ``lax.switch`` in ``vmap``) show;
* ``train``: the learner's jitted chunk (``train.updates_per_chunk`` updates) of the
  config, as ``python -m jaxnav.train`` runs it;
* ``eval``: the periodic held-out evaluation (``train.eval_worlds`` worlds, one episode
  each, ``env.max_steps`` steps).

Configs: ``sac.yaml`` (random obstacles, padded 8 walls / 8 pillars), ``sac.yaml`` padded
to the mixture's sizes (16 / 9 / 4 pedestrians: the padding alone), the same without the
pedestrian slots, ``sac_mix.yaml``; ``turtlebot3_generalist.yaml`` with the straight and
with the geodesic progress term (what its distance fields cost at reset):

    python benchmarks/mixture_speed.py --worlds 32 --configs turtlebot3_generalist.yaml \
        "turtlebot3_generalist.yaml, geodesic"
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import jax

import jaxnav
from jaxnav.algorithms import make_algorithm
from jaxnav.eval.periodic import held_out_env, make_periodic_evaluate
from jaxnav.wrappers.batched import batched_step

PADDED = [
    "env.scenario.max_segments=16",
    "env.scenario.max_circles=9",
    "env.scenario.max_pedestrians=4",
    "env.max_steps=300",
]
CONFIGS = {
    "sac.yaml": ("sac.yaml", []),
    "sac.yaml padded like the mix": ("sac.yaml", PADDED),
    "sac.yaml padded, no pedestrian slots": ("sac.yaml", [*PADDED[:2], PADDED[3]]),
    "sac_mix.yaml": ("sac_mix.yaml", []),
    "turtlebot3_generalist.yaml": ("turtlebot3_generalist.yaml", []),
    # the geodesic progress term: a distance field per robot at every reset
    "turtlebot3_generalist.yaml, geodesic": (
        "turtlebot3_generalist.yaml",
        ["env.reward.weights.progress=0.0", "env.reward.weights.geodesic=0.5"],
    ),
}


def _timed(fn, args, repeats: int, thread=None):
    """(compile s, median s of the steady state)."""
    t0 = time.perf_counter()
    compiled = fn.lower(*args).compile()
    compile_s = time.perf_counter() - t0
    out = compiled(*args)  # warm-up
    jax.block_until_ready(out)
    times = []
    for _ in range(repeats):
        if thread is not None:
            args = thread(out, args)
        t0 = time.perf_counter()
        out = compiled(*args)
        jax.block_until_ready(out)
        times.append(time.perf_counter() - t0)
    return compile_s, statistics.median(times)


def sim(cfg, worlds: int, steps: int, repeats: int) -> dict:
    env, params = jaxnav.make_env(cfg.env)
    v_step = batched_step(env)
    obs, state = jax.jit(jax.vmap(env.reset, (0, None)))(
        jax.random.split(jax.random.PRNGKey(0), worlds), params
    )

    @jax.jit
    def run(state, key):
        def body(st, k):
            ka, ks = jax.random.split(k)
            act = jax.random.uniform(ka, (worlds, env.num_agents, 2), minval=-1.0, maxval=1.0)
            _, st, rew, *_ = v_step(jax.random.split(ks, worlds), st, act, params)
            return st, rew.sum()

        return jax.lax.scan(body, state, jax.random.split(key, steps))

    thread = lambda out, args: (out[0], jax.random.fold_in(args[1], 1))
    c, med = _timed(run, (state, jax.random.PRNGKey(1)), repeats, thread)
    return {
        "compile_s": round(c, 2),
        "median_s": round(med, 4),
        "env_steps_per_s": worlds * steps / med,
    }


def train(cfg, repeats: int) -> dict:
    env, params = jaxnav.make_env(cfg.env)
    learner = make_algorithm(cfg, env, params)
    state = jax.jit(learner.init)(jax.random.PRNGKey(0))
    chunk = jax.jit(learner.chunk)
    # past SAC's random-action warm-up: time the real updates
    for _ in range(
        -(-cfg.sac.warmup_steps // learner.steps_per_update // cfg.train.updates_per_chunk)
    ):
        state, _ = chunk(state)
    thread = lambda out, args: (out[0],)
    _, med = _timed(chunk, (state,), repeats, thread)
    steps = learner.steps_per_update * cfg.train.updates_per_chunk
    # compiled during the warm-up chunks: no compile time apart here
    return {"compile_s": None, "median_s": round(med, 4), "env_steps_per_s": steps / med}


def evaluate(cfg, repeats: int) -> dict:
    env, params = jaxnav.make_env(cfg.env)
    ev, ev_params = held_out_env(cfg, env.unwrapped)
    n, t = cfg.train.eval_worlds, ev.unwrapped.cfg.max_steps
    run = make_periodic_evaluate(ev, ev_params, n, t)
    # turning in place (v = 0, full omega): no goal, no wall, so every episode runs its
    # max_steps and n * max_steps steps are simulated (a stage4 pedestrian may still hit
    # the robot and end an episode early)
    policy = lambda obs: jax.numpy.zeros((*obs.shape[:-1], 2)) + jax.numpy.array([-1.0, 1.0])
    fn = jax.jit(lambda key: run(policy, key))
    c, med = _timed(fn, (jax.random.PRNGKey(0),), repeats)
    return {"compile_s": round(c, 2), "median_s": round(med, 4), "env_steps_per_s": n * t / med}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", nargs="*", default=["sim", "train", "eval"])
    ap.add_argument("--configs", nargs="*", default=list(CONFIGS), help="names of CONFIGS")
    ap.add_argument("--json")
    args = ap.parse_args()
    rows = []
    for what in args.only:
        for name in args.configs:
            path, extra = CONFIGS[name]
            cfg = jaxnav.load_config(path, extra)
            if what == "sim":
                row = sim(cfg, args.worlds, args.steps, args.repeats)
            elif what == "train":
                row = train(cfg, args.repeats)
            else:
                row = evaluate(cfg, args.repeats)
            row = {"what": what, "config": name, **row, "device": jax.devices()[0].device_kind}
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
