"""The host loop shared by all learners: jitted chunks, evaluation, checkpoints, resume,
interruption and the end of a run. The run directory is :mod:`jaxnav.run_dir`'s, the
logs :mod:`jaxnav.train_log`'s, the learner any :class:`jaxnav.algorithms.base.Learner`.

Exit codes of :func:`run_training`: 0 done, 1 stopped on non-finite values, 130
interrupted (SIGINT/SIGTERM) after saving a checkpoint.
"""

from __future__ import annotations

import os
import signal
from functools import partial
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import jaxnav
from jaxnav import distributed
from jaxnav.algorithms import make_algorithm
from jaxnav.algorithms.base import Learner, init_over_seeds
from jaxnav.checkpoint import CheckpointDir
from jaxnav.config import Config
from jaxnav.curriculum import WorldMix
from jaxnav.eval.periodic import held_out_env, make_periodic_evaluate
from jaxnav.eval.rollout import eval_key
from jaxnav.export import export_seeds
from jaxnav.run_dir import RunDir, load_run
from jaxnav.scenarios.mixture import set_weights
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
    """Train per ``cfg`` in ``run_dir`` (config.yaml written first). See module doc.

    On several devices the worlds are sharded over them (:mod:`jaxnav.distributed`); in
    a multi-process run every process calls this, and only process 0 writes files."""
    tc = cfg.train
    topo = distributed.setup(tc)  # before anything touches a device
    main = topo.is_main
    rd = RunDir.create(run_dir, cfg) if main else RunDir(run_dir, tc.keep_checkpoints)
    setup_compile_cache(tc.compile_cache)
    seeds = [tc.seed + i for i in range(tc.num_seeds)]
    log = TrainLog(
        rd.path, seeds, tensorboard=tc.tensorboard and main, progress=tc.progress and main
    )
    env, env_params = jaxnav.make_env(cfg.env)
    mix = WorldMix.of(cfg, env.unwrapped.mixture, len(seeds))
    if mix is not None:  # the first worlds (learner init) already follow the curriculum
        env_params = set_weights(env_params, mix.weights[0])
    algo = make_algorithm(cfg, env, env_params)
    distributed.check_divisible(cfg, algo, topo.num_devices)
    run = _Session(cfg, rd, log, env, algo, seeds, topo, mix)
    if resume:
        run.resume()
    if main:
        log.start(*rd.open_metrics(run.updates), run.spu, run.algo.num_updates, run.updates)
    else:
        log.start(open(os.devnull, "w"), [], run.spu, run.algo.num_updates, run.updates)
    try:
        with _Interrupt() as interrupt:
            code = _train(run, interrupt)
    finally:
        log.close()
    if main:
        rd.plot()
    return code


def _train(run: _Session, interrupt: _Interrupt) -> int:
    """Chunks until the run is done, diverges or is interrupted; the exit code."""
    tc, k = run.cfg.train, run.cfg.train.updates_per_chunk
    while run.updates < run.algo.num_updates:
        prev = run.updates
        new_state, m, finite = run.chunk(run.state)
        m = run.topo.to_host(m)  # replicated: the same on every process
        if not (np.isfinite(m["loss"]).all() and bool(run.topo.to_host(finite))):
            return run.stop_nonfinite(m, prev)
        run.state, run.updates = new_state, prev + k
        run.log.train(m, prev, None if run.mix is None else run.mix.log_rows())
        if run.mix is not None:
            run.mix.update(m)
        if _crossed(prev, run.updates, run.spu, tc.eval_every):
            run.evaluate()
        if _crossed(prev, run.updates, run.spu, tc.checkpoint_every):
            run.save(run.rd.checkpoints)
        # every process stops after the same chunk (a Ctrl-C on one host stops them all)
        if run.topo.any(interrupt.signal is not None):
            return run.stop_interrupted(interrupt.signal)
    run.finish()
    return EXIT_OK


def _crossed(prev: int, updates: int, spu: int, every: int) -> bool:
    """Whether updates ``prev`` -> ``updates`` crossed a multiple of ``every`` env steps
    (never for ``every <= 0``)."""
    return every > 0 and updates * spu // every > prev * spu // every


def _finite(tree) -> jax.Array:
    """Whether every floating leaf of ``tree`` is finite (traceable)."""
    ok = [
        jnp.all(jnp.isfinite(x))
        for x in jax.tree_util.tree_leaves(tree)
        if jnp.issubdtype(x.dtype, jnp.floating)
    ]
    return jnp.all(jnp.stack(ok)) if ok else jnp.asarray(True)


def _with_weights(algo: Learner, state, weights: jax.Array):
    """``algo.chunk(state)`` with the world mixture's (E,) draw weights ``weights``.

    Why this way: learners read ``algo.env_params`` when their chunk is traced (every
    reset inside it draws from those params), so tracing with the weights swapped in as
    a traced value makes them an input of the compiled chunk rather than a constant,
    with no learner knowing about mixtures."""
    fixed = algo.env_params
    algo.env_params = set_weights(fixed, weights)
    try:
        return algo.chunk(state)
    finally:
        algo.env_params = fixed


class _Session:
    """One training session: the compiled functions, the seed-batched learner state
    (sharded over ``topo``'s mesh) and where the run stands (``updates``,
    ``best_success``)."""

    def __init__(
        self,
        cfg: Config,
        rd: RunDir,
        log: TrainLog,
        env,
        algo: Learner,
        seeds,
        topo: distributed.Topology | None = None,
        mix: WorldMix | None = None,
    ):
        self.cfg, self.rd, self.log, self.env, self.algo = cfg, rd, log, env, algo
        self.mix = mix
        self.topo = topo = topo or distributed.make_topology(cfg.train.devices)
        algo = self.algo = topo.adapt(algo)
        self.spu = algo.steps_per_update
        rep = topo.replicated
        width = algo.num_worlds * algo.num_agents
        keys = [jax.random.PRNGKey(s) for s in seeds]  # built inside jit: no host inputs

        def init():
            return topo.shard_state(init_over_seeds(algo.init, jnp.stack(keys)), width)

        self.shardings = topo.shardings(jax.eval_shape(init))
        # a world mixture's (S, E) draw weights are an input: a curriculum moves them
        chunk = over_seeds(algo.chunk if mix is None else partial(_with_weights, algo), len(seeds))
        weights_in = () if mix is None else (rep,)

        def step(state, *weights):
            state, m = chunk(state, *weights)
            return state, m, _finite(state.params)

        # the state is donated: the replay buffer is updated in place
        self.chunk = jax.jit(
            step,
            in_shardings=(self.shardings, *weights_in),
            out_shardings=(self.shardings, rep, rep),
            donate_argnums=0,
        )
        if mix is not None:
            jitted = self.chunk
            self.chunk = lambda state: jitted(
                state, topo.place(np.asarray(mix.weights, np.float32), rep)
            )

        # checkpoints hold the topology-independent layout, gathered to the host
        def canonical(st):
            return topo.canonical_state(algo.checkpoint_state(st))

        self._canonical = jax.jit(
            canonical,
            out_shardings=topo.shardings(jax.eval_shape(canonical, jax.eval_shape(init))),
        )

        def from_checkpoint(fresh, saved):
            full = algo.from_checkpoint(topo.canonical_state(fresh), saved)
            return topo.shard_state(full, width)

        self._from_checkpoint = jax.jit(from_checkpoint, out_shardings=self.shardings)
        # evaluation runs the configured wrapper stack (one episode per world, no resets),
        # maybe in other worlds (train.eval_env)
        ev, ev_params = held_out_env(cfg, env.unwrapped)
        evaluate = make_periodic_evaluate(
            ev, ev_params, cfg.train.eval_worlds, ev.unwrapped.cfg.max_steps
        )
        eval_keys = [eval_key(s) for s in seeds]

        @partial(jax.jit, out_shardings=rep)
        def run_eval(state):
            def one(state, key):
                actor, stats = algo.policy_params(state)
                return evaluate(lambda obs: algo.act(actor, stats, obs), key)

            return jax.vmap(one)(state, jnp.stack(eval_keys))

        self._eval = run_eval
        self.state = jax.jit(init, out_shardings=self.shardings)()
        self.updates, self.best_success = 0, -1.0
        if topo.is_main:
            if topo.num_devices > 1 or topo.num_processes > 1:
                print(topo.describe())
            line = algo.describe(self.state)
            if line is not None:
                print(line)

    def host_state(self):
        """What a checkpoint stores (``algo.checkpoint_state``), in the topology-
        independent layout, as NumPy values on every process (all take part)."""
        return self.topo.to_host(self._canonical(self.state))

    def resume(self) -> None:
        """Continue from the newest checkpoint, whatever topology wrote it: process 0
        reads it, every process gets its values, and they are placed on this mesh."""
        topo = self.topo
        template = self.host_state()
        restored = self.rd.checkpoints.restore_latest(template) if topo.is_main else None
        if not topo.broadcast(np.asarray(restored is not None)):
            if topo.is_main:
                print(f"no checkpoint in {self.rd.checkpoints.dir}: starting from scratch")
            return
        if restored is None:  # not process 0: a stand-in of the right structure
            restored = (0, template, {"updates": 0, "best_success": 0.0})
        _, saved, meta = restored
        if self.mix is not None:
            self.mix.load(topo, meta.get("mix") if topo.is_main else None)
        saved = topo.broadcast(jax.device_get(saved))
        nums = topo.broadcast(np.asarray([meta["updates"], meta["best_success"]], np.float64))
        saved = topo.place(saved, topo.shardings(saved))
        self.state = self._from_checkpoint(self.state, saved)
        self.updates, self.best_success = int(nums[0]), float(nums[1])
        if topo.is_main:
            print(
                f"resumed {self.rd.path} at update {self.updates} "
                f"({self.updates * self.spu:,} env steps)"
            )

    def save(self, to: CheckpointDir) -> Any:
        """Checkpoint to ``to``; the gathered host state, for an export after it."""
        state = self.host_state()  # every process takes part in the gather
        if self.topo.is_main:
            extra = {} if self.mix is None else {"mix": self.mix.state_dict()}
            self.rd.save(to, self.algo, state, self.updates, self.best_success, extra)
        return state

    def evaluate(self) -> dict:
        """Held-out evaluation of every seed, logged; a new best success is saved."""
        res = self.topo.to_host(self._eval(self.state))
        self.log.eval(res, self.updates)
        success = float(np.mean(res["success"]))
        if success > self.best_success:
            self.best_success = success
            self.save(self.rd.best)
        return res

    def stop_nonfinite(self, m: dict, prev: int) -> int:
        if not self.topo.is_main:
            return EXIT_NONFINITE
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

    def stop_interrupted(self, signum: int | None) -> int:
        """Save, export the policy as it is (a run stopped for time is still usable) and
        stop; ``signum`` None: another process was interrupted."""
        host = self.save(self.rd.checkpoints)
        self.log.close_bar()
        if not self.topo.is_main:
            return EXIT_INTERRUPTED
        self.export(host)
        print(
            f"{signal.Signals(signum).name if signum else 'stopped by another process'}: "
            f"saved a checkpoint at "
            f"{self.updates * self.spu:,} env steps in {self.rd.checkpoints.dir} and "
            f"exported its policy to {self.rd.path / 'policy.npz'}; resume "
            f"with: python -m jaxnav.train train.run_dir={self.rd.path} train.resume=true"
        )
        return EXIT_INTERRUPTED

    def export(self, host: Any) -> None:
        """policy.npz (and policy_best.npz, with a best snapshot) from the host state."""
        for out, state in self.rd.policies(self.algo, host):
            export_seeds(out, self.cfg, self.env, self.algo, state)

    def finish(self) -> None:
        """Final evaluation, checkpoint, policy export and summary."""
        self.log.close_bar()
        res = self.evaluate()
        host = self.save(self.rd.checkpoints)
        wall, steps = self.log.elapsed(), self.updates * self.spu
        if not self.topo.is_main:
            return
        self.export(host)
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
