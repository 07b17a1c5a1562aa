"""Scaling out (jaxnav.distributed): 4 forced CPU devices against 1 and 2, two
processes of two devices against one of four, topology-independent checkpoints, bad
device counts. The multi-device work runs in subprocesses (the host device count is
fixed when JAX starts; see tests/scaling_worker.py), one per topology, each doing
several checks; the tests read their results.

Tolerance: the runs compared compute the same global batch with the same random
numbers and the same sampling (1 and 2 devices are told to sample as 4 do, ``shards=4``:
minibatches and replay samples drawn per group of worlds), so they differ only in the
order of float32 reductions: the sums over worlds and samples that GSPMD splits into
per-device partial sums plus an all-reduce. After a few updates (Adam normalizes small
gradient differences into small, not vanishing, parameter differences) that is ~1e-7
relative on the losses and ~1e-6 on the parameters; RTOL/ATOL leave a margin of 100x.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
WORKER = ROOT / "tests" / "scaling_worker.py"
RTOL, ATOL = 1e-4, 1e-5


def _env(devices: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), JAX_PLATFORMS="cpu", PYTHONUNBUFFERED="1")
    # XLA_FLAGS from tests/conftest.py (backend optimizations off) come along, so all
    # the runs compared use the same flags
    flags = f"--xla_force_host_platform_device_count={devices}"
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " " + flags).strip()
    return env


def _free_port() -> int | None:
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]
    except OSError:
        return None


@pytest.fixture(scope="module")
def launched(tmp_path_factory):
    """The two processes of two devices each (loopback, jax.distributed), started first
    so that they compile beside the single-process worker (compiling is single-threaded:
    on 2 cores the three processes overlap), or None where there are no sockets."""
    port = _free_port()
    if port is None:
        yield None
        return
    out = tmp_path_factory.mktemp("multi")
    procs = [
        subprocess.Popen(
            [sys.executable, str(WORKER), "mp", str(out), f"127.0.0.1:{port}", str(i)],
            env=_env(2),
            cwd=out,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for i in range(2)
    ]
    yield procs, out
    for p in procs:
        if p.poll() is None:
            p.kill()


@pytest.fixture(scope="module")
def single(tmp_path_factory, launched):
    """One process, 4 devices: every single-host check (tests/scaling_worker.py)."""
    out = tmp_path_factory.mktemp("scaling")
    proc = subprocess.run(
        [sys.executable, str(WORKER), str(out)],
        env=_env(4),
        cwd=out,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads((out / "results.json").read_text()), out


@pytest.fixture(scope="module")
def multi(launched):
    """The results of the two processes of :func:`launched`."""
    if launched is None:
        pytest.skip("no loopback TCP sockets here: jax.distributed cannot start")
    procs, out = launched
    logs = [p.communicate(timeout=400)[0] for p in procs]
    for p, log in zip(procs, logs):
        assert p.returncode == 0, log[-4000:]
    return [json.loads((out / f"mp{i}.json").read_text()) for i in range(2)], out


def _close(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=RTOL, atol=ATOL, err_msg=k)


def test_four_devices_match_one_with_the_same_global_batch_and_resume_on_two(single):
    res, _ = single
    assert res["ppo4_checkpoints"] == [128, 256]
    # resumed on 1 device from the 4-device run's update-2 checkpoint: updates 3 and 4
    assert res["resume1_updates"] == 2
    for got, want in zip(res["resume1_chunk"], (res["ppo4"]["3"], res["ppo4"]["4"])):
        _close(got, want)
    # ... ending in the 4-device run's final state (networks, optimizer, worlds)
    assert res["resume1_final_diff"] < 1e-5
    # on 2 devices the checkpoint restores exactly
    assert res["resume2_updates"] == 2 and res["resume2_diff"] == 0.0
    # SAC: the second chunk on 1 device from the 4-device checkpoint (replay included)
    assert res["sac_buffer_rows"] == 8  # 32 world steps of 8 worlds came back in place
    for got, want in zip(res["sac1_chunk2"], res["sac4_chunk2"]):
        _close(got, want)
    assert res["sac4_chunk2"][0]["critic_loss"] > 0  # learning had started


def test_gradients_are_averaged_not_summed(single):
    """A sum over 4 devices would make PPO's gradient norm 4x the single-device one
    (Adam would hide it in the parameters, so the norm itself is compared)."""
    res, _ = single
    for got, want in zip(res["resume1_chunk"], (res["ppo4"]["3"], res["ppo4"]["4"])):
        assert got["grad_norm"] == pytest.approx(want["grad_norm"], rel=RTOL)
        assert want["grad_norm"] < 3 * got["grad_norm"]
    for got, want in zip(res["sac1_chunk2"], res["sac4_chunk2"]):
        assert got["critic_loss"] == pytest.approx(want["critic_loss"], rel=RTOL)


def test_a_four_device_checkpoint_exports_on_one(single):
    res, _ = single  # (resuming on 1 and 2: the first test)
    assert res["export_exit"] == 0 and res["export_same"]


def test_bad_device_counts_fail_with_one_line_naming_the_key(single):
    bad = single[0]["bad"]
    assert bad["worlds"].startswith("env.num_worlds: 6 worlds do not split over 4 devices")
    assert bad["too_many"].startswith("train.devices: asked for 8 devices")
    assert bad["minibatch"].startswith("ppo.num_minibatches: minibatches of 6 samples")
    assert bad["sac_batch"].startswith("sac.batch_size: 30 does not split over 4")
    assert bad["sac_buffer"].startswith("sac.buffer_size: 1001 is not a whole number")
    assert all("\n" not in v for v in bad.values())


def test_bad_device_count_on_the_command_line_exits_2():
    proc = subprocess.run(
        [sys.executable, "-m", "jaxnav.train", "config=smoke.yaml", "train.devices=two"],
        env=_env(1),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: train.devices: expected all"), lines


@pytest.mark.sockets
def test_two_processes_of_two_devices_match_one_process_of_four(single, multi):
    res, _ = single
    (p0, p1), out = multi
    assert p0["devices"] == p1["devices"] == 4 and p0["local"] == p1["local"] == 2
    assert p0["updates"] == p1["updates"]  # every process sees the same replicated metrics
    for u, got in enumerate(p0["updates"], start=1):
        _close(got, {k: res["ppo4"][str(u)][k] for k in got})
    # only process 0 wrote the checkpoint; a stop asked by one process stops both
    assert p0["wrote"] == ["step_000000000256"]
    assert p0["stop_if_process_1"] and p1["stop_if_process_1"]
    assert not p0["stop_if_none"] and not p1["stop_if_none"]
