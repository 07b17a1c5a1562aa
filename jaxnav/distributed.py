"""Scaling out with JAX itself: one device, the devices of a node, or several hosts.

The world axis of the training state is sharded over a one-axis device mesh
(``jax.make_mesh``, axis :data:`AXIS`) and everything else (networks, optimizer state,
normalizer statistics, counters) is replicated; the learners' chunk is jitted with
those shardings (GSPMD). The learners are the single-device code unchanged: their means
and sums over worlds, agents and minibatches become cross-device all-reduces that XLA
inserts, so gradients and the observation-normalizer statistics are *averaged* over
the global batch, and every device ends each update with the same networks.

What is sharded, by field name of the learner's state (seed axis first):

* ``env_state``, ``obs``, ``ret_acc``: world axis first (W, ...);
* ``window``: SAC's n-step window (n_step, W * N, ...), world-major agents second;
* ``buffer``: a replay buffer (``data``/``ptr``/``size``, ``add``/``sample``) becomes a
  :class:`ShardedReplayBuffer` on more than one device: one replay shard per device
  holding the transitions of that device's worlds, each device sampling its share of
  the minibatch from its own shard.

Multi-host: :func:`setup` calls ``jax.distributed.initialize`` when ``train.coordinator``
is set or the environment names a cluster (``JAX_COORDINATOR_ADDRESS``, a SLURM job step
of several tasks, Open MPI); each process then feeds its local devices of the global
mesh. Only process 0 writes files; the host loop agrees on when to stop with
:meth:`Topology.any`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.sharding import NamedSharding
from jax.sharding import PartitionSpec as P

from jaxnav.config import ConfigError

AXIS = "worlds"  # the mesh axis the worlds are split over
# fields of a learner state -> the axis (after the seed axis) that runs over worlds
WORLD_FIELDS = {"env_state": 0, "obs": 0, "ret_acc": 0, "window": 1}

_initialized = False


def _cluster_env() -> bool:
    """Whether the environment names a multi-process job jax.distributed can read."""
    e = os.environ
    if e.get("JAX_COORDINATOR_ADDRESS"):
        return True
    if "SLURM_STEP_ID" in e and int(e.get("SLURM_NTASKS", "1")) > 1:
        return True
    return int(e.get("OMPI_COMM_WORLD_SIZE", "1")) > 1


def initialize(coordinator: str = "", num_processes: int = 0, process_id: int = -1) -> None:
    """``jax.distributed.initialize`` once, from the arguments (``train.coordinator``,
    ``train.num_processes``, ``train.process_id``) or the cluster environment; a no-op
    for a single process. Must run before anything touches a device."""
    global _initialized
    if _initialized or not (coordinator or _cluster_env()):
        return
    if jax.config.jax_platforms and "cpu" in jax.config.jax_platforms.split(","):
        # CPU devices of several processes talk through gloo
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    kwargs: dict[str, Any] = {}
    if coordinator:
        kwargs["coordinator_address"] = coordinator
    if num_processes > 0:
        kwargs["num_processes"] = num_processes
    if process_id >= 0:
        kwargs["process_id"] = process_id
    jax.distributed.initialize(**kwargs)
    _initialized = True


def parse_devices(value: str) -> int | None:
    """``train.devices``: ``all`` (None) or a positive device count."""
    v = str(value).strip().lower()
    if v == "all":
        return None
    if not v.isdigit() or int(v) < 1:
        raise ConfigError("train.devices", f"expected all or a positive integer, got {value!r}")
    return int(v)


@dataclass(frozen=True)
class Topology:
    """The device mesh of a run and where this process stands in it."""

    mesh: jax.sharding.Mesh
    # how many device-local pieces the samplers keep (PPO's minibatch shuffle, SAC's
    # replay): the device count, unless a test asks one device to sample as 4 would
    shards: int = 0

    def __post_init__(self):
        if self.shards == 0:
            object.__setattr__(self, "shards", self.mesh.size)

    @property
    def num_devices(self) -> int:
        return self.mesh.size

    @property
    def process_index(self) -> int:
        return jax.process_index()

    @property
    def num_processes(self) -> int:
        return jax.process_count()

    @property
    def is_main(self) -> bool:
        """Process 0: the only one that writes logs, metrics, checkpoints and exports."""
        return self.process_index == 0

    @property
    def replicated(self) -> NamedSharding:
        return NamedSharding(self.mesh, P())

    def describe(self) -> str:
        kind = self.mesh.devices.flat[0].platform
        where = f" in {self.num_processes} processes" if self.num_processes > 1 else ""
        return f"devices: {self.num_devices} {kind}{where}, worlds sharded over '{AXIS}'"

    # -- state layout ---------------------------------------------------------------
    def adapt(self, algo):
        """The learner, sampling device by device: PPO's epoch shuffle permutes within
        each device's worlds (:func:`grouped_minibatches`) so that a minibatch is
        ``1 / shards`` of it from every device and no device gathers the batch."""
        n = self.shards
        if n > 1 and hasattr(algo, "minibatches"):
            shape = (algo.p.num_steps, algo.num_worlds, algo.num_agents)
            m = algo.p.num_minibatches
            algo.minibatches = lambda key, batch: grouped_minibatches(key, batch, shape, m, n)
        return algo

    def shard_state(self, state, width: int):
        """The state as it trains on this mesh (traceable, seed-batched): with more
        than one shard a replay buffer becomes a :class:`ShardedReplayBuffer` with rows
        of ``width`` (= worlds x agents) transitions."""
        if self.shards == 1:
            return state

        def shard(b):
            return jax.vmap(lambda f: ShardedReplayBuffer.from_flat(f, self.shards, width))(b)

        return _map_buffer(state, shard)

    def canonical_state(self, state):
        """The topology-independent layout of a state (what checkpoints hold)."""

        def flat(b):
            return (
                jax.vmap(ShardedReplayBuffer.to_flat)(b)
                if isinstance(b, ShardedReplayBuffer)
                else b
            )

        return _map_buffer(state, flat)

    def shardings(self, state):
        """Per-leaf NamedShardings of a seed-batched state (or its ``eval_shape``)."""
        n = self.num_devices

        def spec(axis, x):
            ndim = len(x.shape)
            if axis < 0 or ndim <= axis + 1 or x.shape[axis + 1] % n:
                return self.replicated
            return NamedSharding(self.mesh, P(*([None] * (axis + 1)), AXIS))

        return jax.tree_util.tree_map(spec, world_axes(state), state)

    def place(self, tree, shardings):
        """Host values (the same on every process) as global arrays with ``shardings``."""

        def put(x, s):
            x = np.asarray(x)
            return jax.make_array_from_callback(x.shape, s, lambda idx: x[idx])

        return jax.tree_util.tree_map(put, tree, shardings)

    def to_host(self, tree):
        """Global arrays as NumPy values on every process (gathered across processes)."""
        if self.num_processes == 1:
            return jax.device_get(tree)
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(tree, tiled=True)

    def broadcast(self, tree):
        """Process 0's host values on every process."""
        if self.num_processes == 1:
            return tree
        from jax.experimental import multihost_utils

        return multihost_utils.broadcast_one_to_all(tree)

    def any(self, flag: bool) -> bool:
        """Whether ``flag`` holds on any process (all processes must call it)."""
        if self.num_processes == 1:
            return bool(flag)
        from jax.experimental import multihost_utils

        flags = multihost_utils.process_allgather(np.asarray([int(flag)], np.int32))
        return bool(np.max(flags))


def make_topology(devices: str = "all", shards: int = 0) -> Topology:
    """A mesh over ``train.devices`` devices: all of them, or N (N / processes local
    devices of every process in a multi-process run). ``shards`` (default: the device
    count) is for tests only (:attr:`Topology.shards`)."""
    want = parse_devices(devices)
    all_devices = jax.devices()
    n = len(all_devices) if want is None else want
    if n > len(all_devices):
        raise ConfigError(
            "train.devices", f"asked for {n} devices but only {len(all_devices)} are visible"
        )
    procs = jax.process_count()
    if n % procs:
        raise ConfigError(
            "train.devices",
            f"{n} devices do not split over {procs} processes: use a multiple of {procs}",
        )
    per = n // procs
    chosen = [d for p in range(procs) for d in _local(all_devices, p)[:per]]
    mesh = jax.make_mesh((n,), (AXIS,), (jax.sharding.AxisType.Auto,), devices=chosen)
    return Topology(mesh, shards)


def _local(devices, process: int):
    return [d for d in devices if d.process_index == process]


def setup(tc) -> Topology:
    """The run's topology from its TrainConfig (multi-host initialization included)."""
    initialize(tc.coordinator, tc.num_processes, tc.process_id)
    return make_topology(tc.devices)


def check_divisible(cfg, algo, n: int) -> None:
    """Every batch that is split over ``n`` devices must split evenly: a ConfigError
    naming the key otherwise."""
    if n == 1:
        return
    w = cfg.env.num_worlds
    if w % n:
        raise ConfigError(
            "env.num_worlds",
            f"{w} worlds do not split over {n} devices (train.devices): use a multiple of {n}",
        )
    if cfg.algo == "ppo":
        p = cfg.ppo
        mb = p.num_steps * w * algo.num_agents // p.num_minibatches
        if mb % n:
            raise ConfigError(
                "ppo.num_minibatches",
                f"minibatches of {mb} samples do not split over {n} devices: "
                f"pick num_minibatches so that num_steps x num_worlds x agents / "
                f"num_minibatches is a multiple of {n}",
            )
    # an off-policy learner's section (sac, or any with a replay buffer_size and a
    # batch_size): a replay shard per device, each drawing its share of the minibatch
    sec = getattr(cfg, cfg.algo, None)
    if hasattr(sec, "buffer_size") and hasattr(sec, "batch_size"):
        if getattr(sec, "prioritized", False):
            raise ConfigError(
                f"{cfg.algo}.prioritized",
                f"prioritized replay runs on one device only (a priority tree per replay "
                f"shard is not built yet): set it false, or train.devices=1 (not {n})",
            )
        if sec.batch_size % n:
            raise ConfigError(
                f"{cfg.algo}.batch_size",
                f"{sec.batch_size} does not split over {n} devices: use a multiple of {n}",
            )
        m = w * algo.num_agents
        if sec.buffer_size % m:
            raise ConfigError(
                f"{cfg.algo}.buffer_size",
                f"{sec.buffer_size} is not a whole number of world steps "
                f"({w} worlds x {algo.num_agents} agents = {m} transitions) as a replay "
                f"shard per device needs: use a multiple of {m}",
            )


def grouped_minibatches(key, batch, shape: tuple[int, int, int], m: int, shards: int):
    """PPO's epoch minibatches (m, B / m, ...) with a permutation per shard: the batch
    (T, W, N, ...) (``shape``) is split by worlds into ``shards`` groups of
    W / shards worlds (the worlds of one device), each group is permuted on its own and
    minibatch j takes piece j of every group, shard-major. The same distribution of
    minibatches as one global permutation (uniform, without replacement within an
    epoch, stratified by device), without moving samples between devices."""
    t, w, n = shape
    per = t * w * n // shards
    keys = jax.random.split(key, shards)
    perms = jax.vmap(lambda k: jax.random.permutation(k, per))(keys)

    def cut(x):
        rest = x.shape[3:]
        g = x.reshape(t, shards, w // shards, n, *rest)
        g = jnp.moveaxis(g, 1, 0).reshape(shards, per, *rest)  # the worlds of a shard
        g = jax.vmap(lambda xs, p: xs[p])(g, perms)
        g = g.reshape(shards, m, per // m, *rest)
        return jnp.swapaxes(g, 0, 1).reshape(m, shards * (per // m), *rest)

    return jax.tree_util.tree_map(cut, batch)


# -- which leaves run over worlds ----------------------------------------------------
def world_axes(state):
    """A pytree like ``state`` (seed-batched) with, per leaf, the axis after the seed
    axis that runs over worlds, or -1 (replicated)."""

    def field_axes(value, axis):
        return jax.tree_util.tree_map(lambda _: axis, value)

    if not hasattr(state, "__dataclass_fields__"):
        return jax.tree_util.tree_map(lambda _: -1, state)
    out = {}
    for name in state.__dataclass_fields__:
        value = getattr(state, name)
        # buffers: only the transitions split; ptr, size and any priorities (one device
        # only, see check_divisible) are replicated
        if isinstance(value, ShardedReplayBuffer):  # (R, M, ...): agents second
            out[name] = field_axes(value, -1).replace(data=field_axes(value.data, 1))
        elif value is not None and _is_buffer(value):  # flat (capacity, ...): split, too
            out[name] = field_axes(value, -1).replace(data=field_axes(value.data, 0))
        else:
            out[name] = field_axes(value, WORLD_FIELDS.get(name, -1))
    return state.replace(**out)


def _is_buffer(x) -> bool:
    return all(hasattr(x, a) for a in ("data", "ptr", "size", "add", "sample"))


def _map_buffer(state, fn):
    if not hasattr(state, "__dataclass_fields__"):
        return state
    b = getattr(state, "buffer", None)
    if b is None or not _is_buffer(b):
        return state
    return state.replace(buffer=fn(b))


# -- one replay shard per device -----------------------------------------------------
@struct.dataclass
class ShardedReplayBuffer:
    """A replay buffer whose transitions are (R, M, ...): R world steps of the M = W * N
    agents (world-major), so that sharding the M axis gives every device the replay of
    its own worlds. ``add`` writes one world step (M transitions) as a row; ``sample``
    draws ``batch / shards`` transitions from every shard (device), concatenated shard
    by shard, so the learner's gradient over the batch is each device's gradient on its
    own samples, averaged. Same interface as the flat buffer; :meth:`to_flat` and
    :meth:`from_flat` convert exactly (the flat buffer of capacity R * M writes M
    transitions at a time, so slot i is row i // M, agent i % M)."""

    data: Any  # every leaf (R, M, ...)
    ptr: jax.Array  # () int32 next row
    size: jax.Array  # () int32 filled transitions (rows * M)
    shards: int = struct.field(pytree_node=False, default=1)
    flat_cls: Any = struct.field(pytree_node=False, default=None)

    @property
    def rows(self) -> int:
        return jax.tree_util.tree_leaves(self.data)[0].shape[0]

    @property
    def width(self) -> int:
        return jax.tree_util.tree_leaves(self.data)[0].shape[1]

    @property
    def capacity(self) -> int:
        return self.rows * self.width

    @classmethod
    def from_flat(cls, flat, shards: int, width: int) -> ShardedReplayBuffer:
        """From a flat buffer (one seed) written ``width`` transitions at a time."""
        rows = jax.tree_util.tree_leaves(flat.data)[0].shape[0] // width
        data = jax.tree_util.tree_map(lambda x: x.reshape(rows, width, *x.shape[1:]), flat.data)
        return cls(data, flat.ptr // width, flat.size, shards, type(flat))

    def to_flat(self):
        data = jax.tree_util.tree_map(lambda x: x.reshape(-1, *x.shape[2:]), self.data)
        return self.flat_cls(data, self.ptr * self.width, self.size)

    # uniform replay only (check_divisible refuses prioritized replay on several devices)
    priority = None
    prioritized = False

    def add(self, batch: Any, valid: jax.Array | None = None) -> ShardedReplayBuffer:
        """Append one world step: a batch of exactly M transitions (one per agent);
        ``valid`` only matters to prioritized replay, as in the flat buffer."""
        n = jax.tree_util.tree_leaves(batch)[0].shape[0]
        if n != self.width:
            raise ValueError(
                f"a sharded replay buffer takes one world step ({self.width} transitions, "
                f"worlds x agents) per add, got {n}"
            )
        data = jax.tree_util.tree_map(
            lambda d, x: jax.lax.dynamic_update_index_in_dim(d, x.astype(d.dtype), self.ptr, 0),
            self.data,
            batch,
        )
        return self.replace(
            data=data,
            ptr=(self.ptr + 1) % self.rows,
            size=jnp.minimum(self.size + self.width, self.capacity),
        )

    def sample(self, key: jax.Array, batch_size: int, beta: jax.Array | float = 1.0):
        """``(transitions, flat indices, weights)`` like the flat buffer's:
        ``batch_size / shards`` transitions from every shard, uniformly (with replacement)
        over its filled rows and its own agents; weights 1."""
        n, m = self.shards, self.width
        per, cols = batch_size // n, m // n
        k_row, k_col = jax.random.split(key)
        filled = jnp.maximum(self.size // m, 1)
        row = jax.random.randint(k_row, (n, per), 0, filled)
        col = jax.random.randint(k_col, (n, per), 0, cols)

        def take(x):
            view = x.reshape(x.shape[0], n, cols, *x.shape[2:])  # (R, shard, agent, ...)
            got = jax.vmap(lambda v, r, c: v[r, c], (1, 0, 0))(view, row, col)
            return got.reshape(batch_size, *x.shape[2:])

        flat_idx = (row * m + jnp.arange(n)[:, None] * cols + col).reshape(batch_size)
        return jax.tree_util.tree_map(take, self.data), flat_idx, jnp.ones((batch_size,))
