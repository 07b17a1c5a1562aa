"""The multi-device half of tests/test_scaling.py, run in a subprocess with
``XLA_FLAGS=--xla_force_host_platform_device_count=4`` (the device count is fixed when
JAX starts). ``python tests/scaling_worker.py OUT`` writes ``OUT/results.json``;
``python tests/scaling_worker.py mp OUT HOST:PORT I`` is process I of two (two devices
each) and writes ``OUT/mp<I>.json``.

One process does every single-host check, so that each program compiles once:

* a 4-device PPO session: 4 updates in 2 chunks, a checkpoint after each;
* the same run from its update-2 checkpoint on 1 device that samples as 4 do
  (``shards=4``): its updates 3 and 4 against the 4-device run's; the checkpoint
  restored on 2 devices;
* SAC: 4 devices for two chunks (the replay buffer in the checkpoint), the second chunk
  again on 1 device from the checkpoint of the first;
* export on 1 device from the 4-device run (``jaxnav.export``);
* bad device counts.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import jax
import numpy as np

import jaxnav
from jaxnav import distributed
from jaxnav.algorithms import make_algorithm
from jaxnav.config import ConfigError
from jaxnav.run_dir import RunDir
from jaxnav.runner import _Session, run_training
from jaxnav.train_log import TrainLog

# the tiny PPO run the tests compare: 8 worlds (2 per device on 4), 8 steps per
# update (64 env steps), 2 updates per chunk
PPO = ["ppo.anneal_lr=false", "env.max_steps=30", "ppo.num_steps=8", "train.keep_checkpoints=3"]
SAC = [
    "algo=sac",
    "env.max_steps=30",
    "sac.buffer_size=256",
    "sac.batch_size=16",
    "sac.warmup_steps=16",
    "sac.gradient_steps=2",
    "sac.checkpoint_buffer=true",
    "train.updates_per_chunk=4",
]
KEYS = ("loss", "grad_norm", "value_loss", "approx_kl", "return_sum", "active_steps")
SAC_KEYS = ("loss", "critic_loss", "actor_loss", "q_mean", "alpha", "buffer_size")


def cfg_of(run_dir, *extra):
    return jaxnav.load_config("smoke.yaml", [f"train.run_dir={run_dir}", *extra])


def session(cfg, devices: str, shards: int = 0) -> _Session:
    env, env_params = jaxnav.make_env(cfg.env)
    algo = make_algorithm(cfg, env, env_params)
    topo = distributed.make_topology(devices, shards)
    distributed.check_divisible(cfg, algo, topo.shards)
    rd = RunDir(cfg.train.run_dir, cfg.train.keep_checkpoints)
    log = TrainLog(rd.path, [cfg.train.seed], progress=False)
    return _Session(cfg, rd, log, env, algo, [cfg.train.seed], topo)


def chunk_metrics(s: _Session, keys) -> list[dict]:
    """One chunk of ``s``; per update the metrics ``keys``."""
    s.state, m, _ = s.chunk(s.state)
    m = jax.device_get(m)
    return [{k: float(m[k][0, j]) for k in keys} for j in range(m["loss"].shape[1])]


def leaves(state) -> list[np.ndarray]:
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(state)]


def max_diff(a, b) -> float:
    d = [np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64)) for x, y in zip(a, b)]
    return max(float(np.max(x, initial=0.0)) for x in d)


def ppo_checks(out: Path) -> dict:
    res: dict = {}
    run4 = out / "ppo4"
    cfg = cfg_of(run4, *PPO, "train.devices=4")
    RunDir.create(run4, cfg)  # config.yaml: what jaxnav.export reads
    s4 = session(cfg, "4")
    updates = []
    saved = []
    for _ in range(2):  # two chunks of two updates, a checkpoint after each
        updates += chunk_metrics(s4, KEYS)
        s4.updates += cfg.train.updates_per_chunk
        s4.save(s4.rd.checkpoints)
        saved.append(s4.host_state())
    half_state, final = saved
    res["ppo4"] = {str(u): m for u, m in enumerate(updates, start=1)}
    res["t_ppo4"] = time.perf_counter()
    steps = s4.rd.checkpoints.steps()
    res["ppo4_checkpoints"] = steps
    # resume from the update-2 checkpoint (a copy without the final one) on 1 and 2
    # devices sampling as 4 do: updates 3 and 4 again
    half = out / "ppo_half"
    shutil.copytree(run4, half)
    shutil.rmtree(half / "checkpoints" / f"step_{steps[-1]:012d}")
    s = session(cfg_of(half, *PPO, "train.devices=1"), "1", shards=4)
    s.resume()
    res["resume1_updates"] = s.updates
    res["resume1_chunk"] = chunk_metrics(s, KEYS)
    res["resume1_final_diff"] = max_diff(leaves(s.host_state()), leaves(final))
    res["t_resume1"] = time.perf_counter()
    # on 2 devices: the update-2 state restores exactly (training on from it is the
    # 1-device case above, sharded as the 4-device run is)
    s = session(cfg_of(half, *PPO, "train.devices=2"), "2")
    s.resume()
    res["resume2_updates"] = s.updates
    res["resume2_diff"] = max_diff(leaves(s.host_state()), leaves(half_state))
    res["t_resume2"] = time.perf_counter()
    # export on one device (jaxnav.export: the plain single-device learner restores the
    # 4-device checkpoint) against the 4-device state's own export
    from jaxnav.export import export_seeds
    from jaxnav.export import main as export_main

    (out / "own").mkdir()
    export_seeds(out / "own" / "policy", cfg, s4.env, s4.algo, final)
    res["export_exit"] = export_main([f"run_dir={run4}", f"out={out / 'export'}"])
    a, b = np.load(out / "own" / "policy.npz"), np.load(out / "export" / "policy.npz")
    res["export_same"] = sorted(a.files) == sorted(b.files) and all(
        np.array_equal(a[k], b[k]) for k in a.files
    )
    return res


def sac_checks(out: Path) -> dict:
    res: dict = {}
    run = out / "sac4"
    cfg = cfg_of(run, *SAC, "train.devices=4")
    s4 = session(cfg, "4")
    first = chunk_metrics(s4, SAC_KEYS)
    s4.updates = cfg.train.updates_per_chunk
    s4.save(s4.rd.checkpoints)
    res["sac4_chunk2"] = chunk_metrics(s4, SAC_KEYS)
    s1 = session(cfg_of(run, *SAC, "train.devices=1"), "1", shards=4)
    res["sac4_chunk1"] = first
    s1.resume()
    res["sac1_chunk2"] = chunk_metrics(s1, SAC_KEYS)
    res["sac_buffer_rows"] = int(np.asarray(s1.state.buffer.ptr)[0])
    return res


def bad_counts(out: Path) -> dict:
    res = {}
    cases = {
        "worlds": ["env.num_worlds=6", "train.devices=4"],
        "too_many": ["train.devices=8"],
        "minibatch": ["ppo.num_steps=3", "ppo.num_minibatches=4", "train.devices=4"],
        "sac_batch": ["algo=sac", "sac.batch_size=30", "train.devices=4"],
        "sac_buffer": ["algo=sac", "sac.buffer_size=1001", "train.devices=4"],
    }
    for name, extra in cases.items():
        try:
            run_training(cfg_of(out / f"bad_{name}", *extra), out / f"bad_{name}")
            res[name] = "no error"
        except ConfigError as e:
            res[name] = str(e)
    return res


def main(out: str) -> None:
    out = Path(out)
    assert len(jax.devices()) == 4, jax.devices()
    t0 = time.perf_counter()
    res = ppo_checks(out)
    t1 = time.perf_counter()
    res.update(sac_checks(out))
    t2 = time.perf_counter()
    res["bad"] = bad_counts(out)
    res["seconds"] = {"ppo": t1 - t0, "sac": t2 - t1, "bad": time.perf_counter() - t2}
    (out / "results.json").write_text(json.dumps(res, indent=1))


def multi_process(out: str, coordinator: str, pid: int) -> None:
    """One of two processes of two devices each: the 4-device PPO run's first 4 updates
    on the global mesh, a checkpoint (process 0 writes it), the stop vote."""
    out = Path(out)
    distributed.initialize(coordinator, 2, pid)
    run = out / "mp"
    cfg = cfg_of(run, *PPO, "train.devices=all")
    s = session(cfg, "all")
    res = {"devices": s.topo.num_devices, "local": len(s.topo.mesh.local_devices)}
    res["updates"] = chunk_metrics(s, KEYS[:4]) + chunk_metrics(s, KEYS[:4])
    s.updates = 4
    s.save(s.rd.checkpoints)  # every process gathers, process 0 writes
    res["stop_if_process_1"] = s.topo.any(pid == 1)
    res["stop_if_none"] = s.topo.any(False)
    res["wrote"] = sorted(p.name for p in (run / "checkpoints").glob("step_*"))
    (out / f"mp{pid}.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    if sys.argv[1] == "mp":
        multi_process(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        main(sys.argv[1])
