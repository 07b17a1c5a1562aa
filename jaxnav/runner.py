"""The host loop shared by all learners: jitted chunks, logging, evaluation,
checkpoints, resume, interruption, export and plots.

Exit codes of :func:`run_training`: 0 done, 1 stopped on non-finite values, 130
interrupted (SIGINT/SIGTERM) after saving a checkpoint.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxnav
from jaxnav.algorithms import make_algorithm
from jaxnav.checkpoint import CheckpointDir
from jaxnav.config import Config, ConfigError, save_config
from jaxnav.evaluate import eval_key, held_out_env, make_evaluate
from jaxnav.export import export_seeds
from jaxnav.plots import plot_learning_curves, read_metrics

EXIT_OK, EXIT_NONFINITE, EXIT_INTERRUPTED = 0, 1, 130


def setup_compile_cache(path: str) -> None:
    """Turn on JAX's persistent compilation cache (a second run skips the compile)."""
    if not path:
        return
    d = Path(os.path.expanduser(path))
    d.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(d))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


class _Interrupt:
    """Turns SIGINT/SIGTERM into a flag the loop checks between chunks."""

    def __init__(self):
        self.signal = None
        self._old = {}

    def __enter__(self):
        for s in (signal.SIGINT, signal.SIGTERM):
            self._old[s] = signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.signal is not None:  # a second Ctrl-C: give up at once
            raise KeyboardInterrupt
        self.signal = signum

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)


def _summaries(m: dict, seed: int, k: int) -> dict:
    """Per-update metrics of seed ``seed``, update ``k`` within a chunk, made readable."""
    row = {key: float(v[seed, k]) for key, v in m.items()}
    n = row.pop("episodes")
    out = {"episodes": int(n)}
    for key in ("return", "success", "collision", "timeout", "length"):
        s = row.pop(f"{key}_sum")
        out[key] = s / n if n > 0 else None
    active = max(row.pop("active_steps"), 1.0)
    for key in list(row):
        if key.startswith("reward/"):
            out[key] = row.pop(key) / active  # mean weighted term per agent-step
    out.update(row)
    return out


def _finite(tree) -> bool:
    return all(
        bool(jnp.all(jnp.isfinite(x)))
        for x in jax.tree_util.tree_leaves(tree)
        if jnp.issubdtype(x.dtype, jnp.floating)
    )


def run_training(cfg: Config, run_dir: Path, resume: bool = False) -> int:
    """Train per ``cfg`` in ``run_dir`` (config.yaml written first). See module doc."""
    tc = cfg.train
    run_dir.mkdir(parents=True, exist_ok=True)
    save_config(cfg, run_dir / "config.yaml")
    setup_compile_cache(tc.compile_cache)
    tb = None
    if tc.tensorboard:
        try:
            from tensorboardX import SummaryWriter
        except ImportError:
            raise ConfigError(
                "train.tensorboard", "needs tensorboardX: pip install 'jaxnav[tensorboard]'"
            ) from None
        tb = SummaryWriter(str(run_dir / "tensorboard"))

    env, env_params = jaxnav.make_env(cfg.env)
    algo = make_algorithm(cfg, env, env_params)
    # evaluation runs the bare simulator (one episode, no resets), maybe in other worlds
    bare, bare_params = held_out_env(cfg, env.unwrapped, env_params)
    seeds = [tc.seed + i for i in range(tc.num_seeds)]
    init = jax.jit(jax.vmap(algo.init))
    # the state is donated: the replay buffer is updated in place
    chunk = jax.jit(over_seeds(algo.chunk, tc.num_seeds), donate_argnums=0)
    evaluate = make_evaluate(bare, bare_params, tc.eval_worlds, bare.cfg.max_steps)
    eval_keys = jnp.stack([eval_key(s) for s in seeds])

    @jax.jit
    @jax.vmap
    def run_eval(state, key):
        actor, stats = algo.policy_params(state)
        return evaluate(lambda obs: algo.act(actor, stats, obs), key)

    state = init(jnp.stack([jax.random.PRNGKey(s) for s in seeds]))
    if hasattr(algo, "buffer_bytes"):
        stored = "included in" if cfg.sac.checkpoint_buffer else "left out of"
        print(
            f"replay buffer: {cfg.sac.buffer_size:,} transitions per seed, "
            f"{algo.buffer_bytes(state) / 2**20:,.0f} MiB ({stored} checkpoints)"
        )
    ckpts = CheckpointDir(run_dir / "checkpoints", tc.keep_checkpoints)
    best = CheckpointDir(run_dir / "best", 1)
    metrics_path = run_dir / "metrics.jsonl"
    updates, best_success = 0, -1.0
    if resume:
        restored = ckpts.restore_latest(algo.checkpoint_state(state))
        if restored is None:
            print(f"no checkpoint in {ckpts.dir}: starting from scratch")
        else:
            state, meta = algo.from_checkpoint(state, restored[1]), restored[2]
            updates, best_success = meta["updates"], meta["best_success"]
            # drop log lines written after the checkpoint: they will be written again
            rows = [r for r in read_metrics(run_dir) if r["update"] <= updates]
            metrics_path.write_text("".join(json.dumps(r) + "\n" for r in rows))
            print(
                f"resumed {run_dir} at update {updates} "
                f"({updates * algo.steps_per_update:,} env steps)"
            )
    elif metrics_path.exists():
        metrics_path.unlink()

    spu, k = algo.steps_per_update, tc.updates_per_chunk
    total = algo.num_updates * spu
    eval_every = tc.eval_every if tc.eval_every > 0 else math.inf
    log = metrics_path.open("a")

    def env_steps(u):
        return u * spu

    def save(to: CheckpointDir):
        to.save(
            env_steps(updates),
            algo.checkpoint_state(state),
            {"updates": updates, "best_success": best_success, "env_steps": env_steps(updates)},
        )

    def do_eval():
        nonlocal best_success
        res = jax.device_get(run_eval(state, eval_keys))
        for i, s in enumerate(seeds):
            row = {
                "kind": "eval",
                "seed": s,
                "update": updates,
                "env_steps": env_steps(updates),
                **{f"eval/{key}": float(v[i]) for key, v in res.items()},
            }
            log.write(json.dumps(row) + "\n")
            if tb is not None:
                for key, v in row.items():
                    if key.startswith("eval/"):
                        tb.add_scalar(
                            f"{key}/seed{s}" if len(seeds) > 1 else key, v, row["env_steps"]
                        )
        log.flush()
        success = float(np.mean(res["success"]))
        if success > best_success:
            best_success = success
            save(best)
        return res

    from tqdm import tqdm

    bar = tqdm(
        total=total,
        initial=env_steps(updates),
        unit="step",
        unit_scale=True,
        disable=not tc.progress,
        dynamic_ncols=True,
        file=sys.stdout,
    )
    t_start, steps_start = time.perf_counter(), env_steps(updates)
    code = EXIT_OK
    with _Interrupt() as interrupt:
        while updates < algo.num_updates:
            prev = updates
            new_state, m = chunk(state)
            m = jax.device_get(m)
            bad = [key for key in ("loss",) if not np.isfinite(m[key]).all()]
            if bad or not _finite(new_state.params):
                u = (
                    prev + 1 + int(np.argmax(~np.isfinite(m["loss"]).all(axis=0)))
                    if bad
                    else prev + k
                )
                bar.close()
                kept = ckpts.steps()
                where = (
                    f"the last good checkpoint ({kept[-1]:,} env steps) is in {ckpts.dir}"
                    if kept
                    else "no checkpoint had been saved yet"
                )
                print(
                    f"error: non-finite loss or parameters at update {u} (between env steps "
                    f"{env_steps(prev):,} and {env_steps(prev + k):,}); stopped without saving "
                    f"them; {where}"
                )
                code = EXIT_NONFINITE
                break
            state, updates = new_state, prev + k
            elapsed = time.perf_counter() - t_start
            sps = (env_steps(updates) - steps_start) / max(elapsed, 1e-9)
            for i, s in enumerate(seeds):
                for j in range(k):
                    row = {
                        "kind": "train",
                        "seed": s,
                        "update": prev + j + 1,
                        "env_steps": env_steps(prev + j + 1),
                        "sps": sps,
                        **_summaries(m, i, j),
                    }
                    log.write(json.dumps(row) + "\n")
                    if tb is not None and i == 0:
                        for key, v in row.items():
                            if isinstance(v, float):
                                tb.add_scalar(key, v, row["env_steps"])
            log.flush()
            last = _summaries(m, 0, k - 1)
            bar.update(env_steps(updates) - env_steps(prev))
            bar.set_postfix_str(
                f"sps={sps:,.0f} ret={_fmt(last['return'])} succ={_fmt(last['success'])} "
                f"coll={_fmt(last['collision'])}"
            )
            if env_steps(updates) // eval_every > env_steps(prev) // eval_every:
                do_eval()
            if env_steps(updates) // tc.checkpoint_every > env_steps(prev) // tc.checkpoint_every:
                save(ckpts)
            if interrupt.signal is not None:
                save(ckpts)
                bar.close()
                name = signal.Signals(interrupt.signal).name
                print(
                    f"{name}: saved a checkpoint at {env_steps(updates):,} env steps in "
                    f"{ckpts.dir}; resume with: python -m jaxnav.train "
                    f"train.run_dir={run_dir} train.resume=true"
                )
                code = EXIT_INTERRUPTED
                break
        else:
            bar.close()
            res = do_eval()
            save(ckpts)
            _export_all(cfg, env, algo, state, run_dir, best)
            wall = time.perf_counter() - t_start
            summary = {
                "env_steps": env_steps(updates),
                "updates": updates,
                "wall_s_this_session": round(wall, 1),
                **{f"eval/{key}": float(np.mean(v)) for key, v in res.items()},
            }
            (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
            print(
                f"done: {env_steps(updates):,} env steps in {wall:.0f} s; "
                f"held-out success {float(np.mean(res['success'])):.3f}, collision "
                f"{float(np.mean(res['collision'])):.3f}; policy: {run_dir / 'policy.npz'}"
            )
    log.close()
    if tb is not None:
        tb.close()
    if read_metrics(run_dir):
        plot_learning_curves([run_dir], run_dir / "learning_curves.png")
    return code


def over_seeds(fn, num_seeds: int):
    """``fn`` over a leading seed axis: ``jax.vmap`` for several seeds, a plain call for
    one (a vmapped ``lax.cond`` evaluates both branches, which would make the training
    stack's batch-level autoreset reset every world again)."""
    if num_seeds > 1:
        return jax.vmap(fn)

    def one(*args):
        out = fn(*jax.tree_util.tree_map(lambda x: x[0], args))
        return jax.tree_util.tree_map(lambda x: x[None], out)

    return one


def load_run(run_dir: str | Path, which: str = "latest"):
    """(cfg, env, algo, state) of a run's checkpoint, seed axis kept.

    ``which``: ``latest``, ``best`` (best held-out success) or a step number.
    """
    run_dir = Path(run_dir)
    if not (run_dir / "config.yaml").exists():
        raise ConfigError("run_dir", f"{run_dir} is not a run directory (no config.yaml)")
    cfg = jaxnav.load_config(run_dir / "config.yaml")
    env, env_params = jaxnav.make_env(cfg.env)
    algo = make_algorithm(cfg, env, env_params)
    seeds = jnp.stack([jax.random.PRNGKey(cfg.train.seed + i) for i in range(cfg.train.num_seeds)])
    template = jax.jit(jax.vmap(algo.init))(seeds)
    ck = CheckpointDir(run_dir / ("best" if which == "best" else "checkpoints"), 1)
    stored = algo.checkpoint_state(template)
    if which in ("latest", "best"):
        restored = ck.restore_latest(stored)
        if restored is None:
            raise ConfigError("checkpoint", f"{run_dir} has no readable {which} checkpoint")
        saved = restored[1]
    else:
        if not which.isdigit() or int(which) not in ck.steps():
            raise ConfigError(
                "checkpoint",
                f"no checkpoint {which!r} in {ck.dir} (steps: {ck.steps()}; or use latest or best)",
            )
        saved = ck.restore(int(which), stored)[0]
    return cfg, env, algo, algo.from_checkpoint(template, saved)


def _export_all(cfg, env, algo, state, run_dir: Path, best: CheckpointDir) -> None:
    """policy.npz/json (final) and policy_best.npz/json (best held-out evaluation)."""
    export_seeds(run_dir / "policy", cfg, env, algo, state)
    restored = best.restore_latest(algo.checkpoint_state(state))
    if restored is not None:
        export_seeds(
            run_dir / "policy_best", cfg, env, algo, algo.from_checkpoint(state, restored[1])
        )


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.3g}"
