"""The host loop shared by all learners: jitted chunks, evaluation, checkpoints, resume,
interruption and the end of a run. The run directory is :mod:`jaxnav.run_dir`'s, the
logs :mod:`jaxnav.train_log`'s, the learner any :class:`jaxnav.algorithms.base.Learner`.

Exit codes of :func:`run_training`: 0 done, 1 stopped on non-finite values, 130
interrupted (SIGINT/SIGTERM) after saving a checkpoint.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxnav
from jaxnav.algorithms import make_algorithm
from jaxnav.algorithms.base import Learner
from jaxnav.checkpoint import CheckpointDir
from jaxnav.config import Config
from jaxnav.eval.periodic import held_out_env, make_periodic_evaluate
from jaxnav.eval.rollout import eval_key
from jaxnav.export import export_seeds
from jaxnav.run_dir import RunDir, load_run
from jaxnav.train_log import TrainLog

EXIT_OK, EXIT_NONFINITE, EXIT_INTERRUPTED = 0, 1, 130

__all__ = [
    "EXIT_INTERRUPTED",
    "EXIT_NONFINITE",
    "EXIT_OK",
    "load_run",  # moved to jaxnav.run_dir; kept here for older imports
    "over_seeds",
    "run_training",
    "setup_compile_cache",
]


def setup_compile_cache(path: str) -> None:
    """Turn on JAX's persistent compilation cache (a second run skips the compile)."""
    if not path:
        return
    d = Path(os.path.expanduser(path))
    d.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(d))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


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


def run_training(cfg: Config, run_dir: Path, resume: bool = False) -> int:
    """Train per ``cfg`` in ``run_dir`` (config.yaml written first). See module doc."""
    tc = cfg.train
    rd = RunDir.create(run_dir, cfg)
    setup_compile_cache(tc.compile_cache)
    seeds = [tc.seed + i for i in range(tc.num_seeds)]
    log = TrainLog(rd.path, seeds, tensorboard=tc.tensorboard, progress=tc.progress)
    env, env_params = jaxnav.make_env(cfg.env)
    run = _Session(cfg, rd, log, env, make_algorithm(cfg, env, env_params), seeds)
    if resume:
        run.resume()
    log.start(*rd.open_metrics(run.updates), run.spu, run.algo.num_updates, run.updates)
    try:
        with _Interrupt() as interrupt:
            code = _train(run, interrupt)
    finally:
        log.close()
    rd.plot()
    return code


def _train(run: _Session, interrupt: _Interrupt) -> int:
    """Chunks until the run is done, diverges or is interrupted; the exit code."""
    tc, k = run.cfg.train, run.cfg.train.updates_per_chunk
    while run.updates < run.algo.num_updates:
        prev = run.updates
        new_state, m = run.chunk(run.state)
        m = jax.device_get(m)
        if not (np.isfinite(m["loss"]).all() and _finite(new_state.params)):
            return run.stop_nonfinite(m, prev)
        run.state, run.updates = new_state, prev + k
        run.log.train(m, prev)
        if _crossed(prev, run.updates, run.spu, tc.eval_every):
            run.evaluate()
        if _crossed(prev, run.updates, run.spu, tc.checkpoint_every):
            run.save(run.rd.checkpoints)
        if interrupt.signal is not None:
            return run.stop_interrupted(interrupt.signal)
    run.finish()
    return EXIT_OK


def _crossed(prev: int, updates: int, spu: int, every: int) -> bool:
    """Whether updates ``prev`` -> ``updates`` crossed a multiple of ``every`` env steps
    (never for ``every <= 0``)."""
    return every > 0 and updates * spu // every > prev * spu // every


def _finite(tree) -> bool:
    return all(
        bool(jnp.all(jnp.isfinite(x)))
        for x in jax.tree_util.tree_leaves(tree)
        if jnp.issubdtype(x.dtype, jnp.floating)
    )


class _Session:
    """One training session: the compiled functions, the seed-batched learner state and
    where the run stands (``updates``, ``best_success``)."""

    def __init__(self, cfg: Config, rd: RunDir, log: TrainLog, env, algo: Learner, seeds):
        self.cfg, self.rd, self.log, self.env, self.algo = cfg, rd, log, env, algo
        self.spu = algo.steps_per_update
        # the state is donated: the replay buffer is updated in place
        self.chunk = jax.jit(over_seeds(algo.chunk, len(seeds)), donate_argnums=0)
        # evaluation runs the configured wrapper stack (one episode per world, no resets),
        # maybe in other worlds (train.eval_env)
        ev, ev_params = held_out_env(cfg, env.unwrapped)
        evaluate = make_periodic_evaluate(
            ev, ev_params, cfg.train.eval_worlds, ev.unwrapped.cfg.max_steps
        )

        @jax.jit
        @jax.vmap
        def run_eval(state, key):
            actor, stats = algo.policy_params(state)
            return evaluate(lambda obs: algo.act(actor, stats, obs), key)

        self._eval, self._eval_keys = run_eval, jnp.stack([eval_key(s) for s in seeds])
        keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
        self.state = jax.jit(jax.vmap(algo.init))(keys)
        self.updates, self.best_success = 0, -1.0
        line = algo.describe(self.state)
        if line is not None:
            print(line)

    def resume(self) -> None:
        restored = self.rd.restore(self.algo, self.state)
        if restored is None:
            print(f"no checkpoint in {self.rd.checkpoints.dir}: starting from scratch")
            return
        self.state, meta = restored
        self.updates, self.best_success = meta["updates"], meta["best_success"]
        print(
            f"resumed {self.rd.path} at update {self.updates} "
            f"({self.updates * self.spu:,} env steps)"
        )

    def save(self, to: CheckpointDir) -> None:
        self.rd.save(to, self.algo, self.state, self.updates, self.best_success)

    def evaluate(self) -> dict:
        """Held-out evaluation of every seed, logged; a new best success is saved."""
        res = jax.device_get(self._eval(self.state, self._eval_keys))
        self.log.eval(res, self.updates)
        success = float(np.mean(res["success"]))
        if success > self.best_success:
            self.best_success = success
            self.save(self.rd.best)
        return res

    def stop_nonfinite(self, m: dict, prev: int) -> int:
        k = self.cfg.train.updates_per_chunk
        bad = ~np.isfinite(m["loss"]).all(axis=0)  # (K,) updates with a bad loss
        u = prev + 1 + int(np.argmax(bad)) if bad.any() else prev + k
        self.log.close_bar()
        kept = self.rd.checkpoints.steps()
        where = (
            f"the last good checkpoint ({kept[-1]:,} env steps) is in {self.rd.checkpoints.dir}"
            if kept
            else "no checkpoint had been saved yet"
        )
        print(
            f"error: non-finite loss or parameters at update {u} (between env steps "
            f"{prev * self.spu:,} and {(prev + k) * self.spu:,}); stopped without saving "
            f"them; {where}"
        )
        return EXIT_NONFINITE

    def stop_interrupted(self, signum: int) -> int:
        self.save(self.rd.checkpoints)
        self.log.close_bar()
        print(
            f"{signal.Signals(signum).name}: saved a checkpoint at "
            f"{self.updates * self.spu:,} env steps in {self.rd.checkpoints.dir}; resume "
            f"with: python -m jaxnav.train train.run_dir={self.rd.path} train.resume=true"
        )
        return EXIT_INTERRUPTED

    def finish(self) -> None:
        """Final evaluation, checkpoint, policy export and summary."""
        self.log.close_bar()
        res = self.evaluate()
        self.save(self.rd.checkpoints)
        for out, state in self.rd.policies(self.algo, self.state):
            export_seeds(out, self.cfg, self.env, self.algo, state)
        wall, steps = self.log.elapsed(), self.updates * self.spu
        self.rd.write_summary(
            {
                "env_steps": steps,
                "updates": self.updates,
                "wall_s_this_session": round(wall, 1),
                **{f"eval/{key}": float(np.mean(v)) for key, v in res.items()},
            }
        )
        print(
            f"done: {steps:,} env steps in {wall:.0f} s; held-out success "
            f"{float(np.mean(res['success'])):.3f}, collision "
            f"{float(np.mean(res['collision'])):.3f}; policy: {self.rd.path / 'policy.npz'}"
        )
