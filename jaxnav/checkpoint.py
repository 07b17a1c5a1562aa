"""Checkpoints: the only module that touches orbax.

Layout under a run directory::

    checkpoints/step_000000409600/   state/ (orbax)  meta.json  COMMITTED
    best/step_.../                   the best snapshot by evaluation success

A snapshot is written to ``<name>.partial`` and renamed only after orbax has finished
and the ``COMMITTED`` marker is written, so a run killed mid-write leaves a
``.partial`` directory that is never picked up (and is cleaned up by the next save).
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

import jax
import numpy as np
from flax import serialization, traverse_util

MARKER = "COMMITTED"
# Heads of a network in the order they were defined: flax's automatic names numbered
# them Dense_0, Dense_1, ... in that order before the layers were named explicitly.
_HEAD_ORDER = ("mean", "raw_log_std", "logits", "value", "q")
_AUTO = re.compile(r"(Encoder|Dense|Conv)_(\d+)")
# State fields added after snapshots were written: an older snapshot restores with these
# taken from the template (their defaults), e.g. a world's map index (-1: no map), the
# agents' presence mask (all present).
_ADDED = re.compile(r"(^|/)(world/grid|agents/present)$")


def _flat(state: Any) -> dict[str, np.ndarray]:
    """Flat {path: array} of a pytree; zero-size arrays (empty padded slots such as no
    pedestrians) are left out, since orbax cannot store them: they come back from the
    template on restore."""
    return {
        k: np.asarray(v)
        for k, v in _flat_all(state).items()
        if v is not None and v is not traverse_util.empty_node and np.size(v) > 0
    }


def _flat_all(state: Any) -> dict[str, Any]:
    return traverse_util.flatten_dict(
        serialization.to_state_dict(state), sep="/", keep_empty_nodes=True
    )


def _checkpointer():
    """Orbax's checkpointer. States arrive here as host (NumPy) values: in a run of
    several processes only process 0 writes and reads (the host loop gathers and
    broadcasts), so orbax is told this process works alone (no barriers with the rest)."""
    import orbax.checkpoint as ocp

    if jax.process_count() == 1:
        return ocp.StandardCheckpointer()
    me = jax.process_index()
    alone = ocp.options.MultiprocessingOptions(primary_host=me, active_processes={me})
    return ocp.StandardCheckpointer(multiprocessing_options=alone)


class CheckpointDir:
    """Step-numbered snapshots in one directory, keeping the newest ``keep``."""

    def __init__(self, directory: str | Path, keep: int):
        self.dir = Path(directory)
        self.keep = keep

    def steps(self) -> list[int]:
        """Committed snapshot steps, oldest first."""
        if not self.dir.exists():
            return []
        out = []
        for d in self.dir.iterdir():
            if d.is_dir() and d.name.startswith("step_") and (d / MARKER).exists():
                try:
                    out.append(int(d.name[5:]))
                except ValueError:
                    continue
        return sorted(out)

    def path(self, step: int) -> Path:
        return self.dir / f"step_{step:012d}"

    def save(self, step: int, state: Any, meta: dict) -> Path:
        """Write ``state`` (any pytree) and ``meta`` (JSON) atomically; prune old ones."""
        self.dir.mkdir(parents=True, exist_ok=True)
        for stale in self.dir.glob("*.partial"):
            shutil.rmtree(stale, ignore_errors=True)
        final = self.path(step)
        tmp = final.with_name(final.name + ".partial")
        ckpt = _checkpointer()
        ckpt.save(tmp.resolve() / "state", _flat(state))
        ckpt.wait_until_finished()
        (tmp / "meta.json").write_text(json.dumps(dict(meta, step=step), indent=1))
        (tmp / MARKER).write_text("ok\n")
        if final.exists():
            shutil.rmtree(final)
        tmp.rename(final)
        for old in self.steps()[: -self.keep]:
            shutil.rmtree(self.path(old), ignore_errors=True)
        return final

    def restore(self, step: int, template: Any) -> tuple[Any, dict]:
        """Restore snapshot ``step`` into the structure of ``template``. Snapshots written
        before the networks named their layers (flax's automatic ``Encoder_0/Dense_0``
        names) are read with their paths renamed, and those from before a state field
        of :data:`_ADDED` existed take it from the template."""
        path = self.path(step)
        target = _flat(template)
        try:
            raw = _checkpointer().restore(path.resolve() / "state", target)
        except Exception:
            raw = _legacy_restore(path.resolve() / "state", target)
            if raw is None:
                raise
        full = _flat_all(template)
        full.update(raw)
        state = serialization.from_state_dict(template, traverse_util.unflatten_dict(full, sep="/"))
        state = jax.tree_util.tree_map(
            lambda t, x: jax.numpy.asarray(x, dtype=t.dtype), template, state
        )
        return state, json.loads((path / "meta.json").read_text())

    def restore_latest(self, template: Any) -> tuple[int, Any, dict] | None:
        """The newest snapshot that restores cleanly (broken ones are skipped with a
        warning), or None if there is none."""
        for step in reversed(self.steps()):
            try:
                state, meta = self.restore(step, template)
                return step, state, meta
            except Exception as e:  # a damaged snapshot: fall back to the one before
                print(
                    f"warning: skipping unreadable checkpoint {self.path(step)}: "
                    f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
                )
        return None


def legacy_path(path: str, names: set[str]) -> str:
    """The explicit-name path of a path written with flax's automatic module names.

    ``names`` are the paths of the current template: a head ``Dense_k`` becomes the k-th
    head (in :data:`_HEAD_ORDER`) that the template has at the same place;
    ``Encoder_0`` becomes ``encoder`` and its ``Dense_i`` / ``Conv_i`` ``hidden_i`` /
    ``conv_i``. Paths without automatic names come back unchanged.
    """
    parts = path.split("/")
    out: list[str] = []
    for part in parts:
        m = _AUTO.fullmatch(part)
        if m is None:
            out.append(part)
        elif m[1] == "Encoder":
            out.append("encoder")
        elif out and out[-1] == "encoder":
            out.append(f"{'conv' if m[1] == 'Conv' else 'hidden'}_{m[2]}")
        else:
            prefix = "/".join(out) + "/"
            heads = [h for h in _HEAD_ORDER if any(n.startswith(prefix + h + "/") for n in names)]
            k = int(m[2])
            out.append(heads[k] if k < len(heads) else part)
    return "/".join(out)


def _legacy_restore(directory: Path, target: dict) -> dict | None:
    """A snapshot with automatic flax names restored under the target's names, or None
    when renaming does not make it fit."""
    ckpt = _checkpointer()
    try:
        stored = traverse_util.flatten_dict(ckpt.restore(directory), sep="/")
    except Exception:
        return None
    names = set(target)
    renamed = {legacy_path(k, names): v for k, v in stored.items()}
    missing = names - set(renamed)
    if set(renamed) - names or any(not _ADDED.search(k) for k in missing):
        return None
    return {
        k: np.asarray(renamed[k]).astype(np.asarray(v).dtype)
        for k, v in target.items()
        if k not in missing
    }
