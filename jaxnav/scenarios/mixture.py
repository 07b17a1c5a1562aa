"""World mixtures (``env.scenario.mix``): every world draws one of several scenarios.

Each entry is the ``env.scenario`` section with some fields overridden
(``{name: stage3}``, ``{name: rooms, rooms: [2, 2], weight: 2}``). At reset a world
draws entry ``e`` with probability ``weights[e] / sum(weights)``, runs that entry's
generator with its own static spec and its own :class:`ScenarioParams`, and pads the
result to the largest padded sizes over the entries (walls, pillars, boxes,
pedestrians), so every world of the batch has one shape. ``World.entry`` records ``e``
(episode statistics split by it). An entry may set its own ``agents_range`` (the number
of robots present in its worlds, e.g. one or two robots among a crowd of pedestrians
while the crossings entries hold up to ten); entries without one take
``env.agents_range``.

Why the weights are in :class:`MixtureParams` (a traced part of ``EnvParams``) and not
in the program: a curriculum (:mod:`jaxnav.curriculum`) moves them between chunks
without a recompile. Under ``vmap`` the ``lax.switch`` over entries evaluates every
entry's generator for every reset (pad-and-select); resets are a small share of a
training step (only finished worlds reset), see README "World mixtures and curricula"
for the measured cost.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxnav.config import ConfigError, EnvConfig, ScenarioConfig, from_dict
from jaxnav.scenarios.common import ScenarioSpec, empty_pedestrians
from jaxnav.scenarios.registry import Generator, scenario, spec_of
from jaxnav.sim.types import Agents, EnvParams, Pedestrians, ScenarioParams, World

# settings of the env as a whole, not of one world source: set at env.scenario's top level
ENV_WIDE = (
    "bank_size",
    "failure_bank",
    "failure_weight",
    "pedestrian_motion",
    "num_waypoints",
    "pedestrian_file",
    "pedestrian_margin",
)
# the entry draw's own key, apart from the key the entry's generator gets (so entry e's
# world for a key is the plain scenario's world for that key); a large fold-in value,
# far from the small counters jax.random.split derives from the same key
_PICK_TAG = 0x2D1F_0A57


def mix_entries(
    sc: ScenarioConfig,
) -> tuple[tuple[ScenarioConfig, float, tuple[int, int] | None], ...]:
    """The validated (scenario, weight, agents_range) entries of ``sc.mix``.

    An entry inherits every field of ``sc`` (but ``mix``) and overrides those it names;
    ``weight`` (default 1) is its share of the draws; ``agents_range`` ([lo, hi], default
    None: ``env.agents_range``) the number of robots present in its worlds (its upper
    bound against ``env.num_agents`` is checked by ``EnvConfig``).

    Raises:
        ConfigError: keyed ``mix[i].<key>`` (the caller prefixes ``env.scenario``).
    """
    if not sc.mix:
        return ()
    base = {f.name: getattr(sc, f.name) for f in dataclasses.fields(sc) if f.name != "mix"}
    out = []
    for i, entry in enumerate(sc.mix):
        key = f"mix[{i}]"
        if not isinstance(entry, dict):
            raise ConfigError(key, "expected a mapping such as {name: stage3, weight: 2}")
        entry = dict(entry)
        if "name" not in entry:
            raise ConfigError(f"{key}.name", "every mix entry names its scenario")
        for k in (*ENV_WIDE, "mix"):
            if k in entry:
                raise ConfigError(
                    f"{key}.{k}", f"applies to all worlds: set env.scenario.{k}, not per entry"
                )
        weight = entry.pop("weight", 1.0)
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) or weight < 0:
            raise ConfigError(f"{key}.weight", f"expected a number >= 0, got {weight!r}")
        agents = _agents_range(entry.pop("agents_range", None), f"{key}.agents_range")
        known = {f.name for f in dataclasses.fields(sc)} - {"mix", *ENV_WIDE}
        for k in entry:
            if k not in known:
                raise ConfigError(
                    f"{key}.{k}",
                    f"unknown key: a mix entry takes weight, agents_range and scenario fields "
                    f"({', '.join(sorted(known))})",
                )
        scenario_i = from_dict(ScenarioConfig, {**base, **entry}, key)
        out.append((scenario_i, float(weight), agents))
    if sum(w for _, w, _ in out) <= 0:
        raise ConfigError("mix", "needs an entry with weight > 0")
    return tuple(out)


def _agents_range(value: Any, key: str) -> tuple[int, int] | None:
    """An entry's ``agents_range``: None, or [lo, hi] of ints with 1 <= lo <= hi."""
    if value is None:
        return None
    ok = (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        and 1 <= value[0] <= value[1]
    )
    if not ok:
        raise ConfigError(key, f"expected [lo, hi] robots with 1 <= lo <= hi, got {value!r}")
    return (int(value[0]), int(value[1]))


@struct.dataclass
class MixtureParams:
    """The traced part of a mixture.

    Attributes:
        weights: (E,) draw weights >= 0 (normalized at the draw).
        scenario: :class:`ScenarioParams` of every entry, each leaf with a leading (E,) axis.
    """

    weights: jax.Array
    scenario: ScenarioParams


def set_weights(params: EnvParams, weights: Any) -> EnvParams:
    """``params`` with the mixture's (E,) draw weights replaced (traceable)."""
    mix = params.mix.replace(weights=jnp.asarray(weights, jnp.float32))
    return params.replace(mix=mix)


def entry_params(params: EnvParams, entry: jax.Array | int) -> EnvParams:
    """``params`` with ``scenario`` set to mixture entry ``entry``'s (traceable); entry
    -1 (a world from no entry, e.g. a failure-bank case) keeps the top-level one. The
    number of robots present stays the world's (drawn at reset from the entry's
    ``agents_range`` or ``env.agents_range``: ``NavEnv._fresh``)."""
    e = jnp.maximum(entry, 0)
    scenario_e = jax.tree_util.tree_map(
        lambda x, top: jnp.where(entry >= 0, x[e], top), params.mix.scenario, params.scenario
    )
    return params.replace(scenario=scenario_e.replace(num_present=params.scenario.num_present))


def _pad_rows(x: jax.Array, mask: jax.Array, n: int) -> tuple[jax.Array, jax.Array]:
    k = x.shape[0]
    pad = jnp.zeros((n - k, *x.shape[1:]), x.dtype)
    return jnp.concatenate([x, pad]), jnp.concatenate([mask, jnp.zeros((n - k,), bool)])


def pad_world(world: World, spec: ScenarioSpec) -> World:
    """``world`` with its walls, pillars and boxes padded (masked off) to ``spec``'s sizes."""
    segs, seg_mask = _pad_rows(world.segments, world.segment_mask, spec.max_segments)
    circ, circ_mask = _pad_rows(world.circles, world.circle_mask, spec.max_circles)
    boxes, box_mask = _pad_rows(world.boxes, world.box_mask, spec.max_boxes)
    return world.replace(
        segments=segs,
        segment_mask=seg_mask,
        circles=circ,
        circle_mask=circ_mask,
        boxes=boxes,
        box_mask=box_mask,
    )


class Mixture:
    """The world source of a config with ``env.scenario.mix`` (built by ``NavEnv``).

    Args:
        cfg: the env config.
        robot_radius: m, the largest robot radius (map entries' free space).
        max_step: m, the farthest a robot moves in one step (map entries' grids).

    Attributes:
        names: (E,) the entries' scenario names. weights: (E,) their configured weights.
        agents_ranges: (E, 2) int32 [lo, hi] robots present in each entry's worlds (the
            entry's own ``agents_range``, else ``env.agents_range``, else all N).
        per_entry_agents: whether some entry sets its own ``agents_range``.
        configs: each entry's env config (``cfg`` with that entry as its scenario).
        spec: the padded sizes every world gets (the largest over the entries).
        grids: the maps of every ``map`` entry in one :class:`GridMaps` (None without).
    """

    def __init__(self, cfg: EnvConfig, robot_radius: float, max_step: float):
        entries = cfg.scenario.mix_entries()
        self.names = tuple(sc.name for sc, _, _ in entries)
        self.weights = np.asarray([w for _, w, _ in entries], np.float32)
        default = cfg.agents_range or (cfg.num_agents, cfg.num_agents)
        self.agents_ranges = np.asarray([a or default for _, _, a in entries], np.int32)
        self.per_entry_agents = any(a is not None for _, _, a in entries)
        self.configs = [dataclasses.replace(cfg, scenario=sc) for sc, _, _ in entries]
        self.specs = [spec_of(c) for c in self.configs]
        self.arenas: list[Any] = [None] * len(entries)  # world files set their own
        self.generators: list[Generator] = []
        maps: list[tuple[str, str, float]] = []  # (path, map_unknown, clearance)
        for i, c in enumerate(self.configs):
            try:
                self.generators.append(self._entry_generator(i, c, robot_radius, maps))
            except ConfigError as e:  # NavEnv-style keys env.scenario.<k>: name the entry
                k = e.key.removeprefix("env.scenario.")
                raise ConfigError(f"env.scenario.mix[{i}].{k}", e.message) from None
        self.grids = self._load_maps(maps, robot_radius, max_step) if maps else None
        big = lambda name: max(getattr(s, name) for s in self.specs)
        self.spec = dataclasses.replace(
            self.specs[0],
            max_segments=big("max_segments"),
            max_circles=big("max_circles"),
            max_boxes=big("max_boxes"),
            max_pedestrians=big("max_pedestrians"),
        )

    def _entry_generator(self, i: int, c: EnvConfig, radius: float, maps: list) -> Generator:
        sc = c.scenario
        if sc.max_segments < 4:
            raise ConfigError("env.scenario.max_segments", "must be >= 4 (the arena walls)")
        if sc.name == "file":
            from jaxnav.scenarios import file_generator
            from jaxnav.scenarios.world_file import load_world_file

            wf = load_world_file(
                sc.file, c.num_agents, sc.max_segments, sc.max_circles, radius, sc.max_boxes
            )
            self.arenas[i] = wf.arena
            return file_generator(wf)
        registered = scenario(sc.name)
        registered.check(c, self.specs[i])
        if sc.name == "map":  # this entry draws among its own maps of the shared grids
            from jaxnav.scenarios.map_world import map_paths

            own = map_paths(c)
            self.specs[i] = dataclasses.replace(self.specs[i], map_range=(len(maps), len(own)))
            maps.extend((p, sc.map_unknown, sc.clearance) for p in own)
        return registered.generate

    @staticmethod
    def _load_maps(maps: list, robot_radius: float, max_step: float):
        from jaxnav.scenarios.map_world import load_map_grids

        paths, unknown, clearance = zip(*maps)
        return load_map_grids(list(paths), list(unknown), max(clearance), robot_radius, max_step)

    @property
    def size(self) -> int:
        """E, the number of entries."""
        return len(self.names)

    def params(self) -> MixtureParams:
        """The entries' :class:`ScenarioParams` (stacked) and configured weights."""
        from jaxnav.sim.params import section_params

        per_entry = [
            section_params(
                ScenarioParams,
                c.scenario,
                num_present=np.int32(c.num_agents),  # replaced by the world's own count
                **({} if a is None else {"arena": np.asarray(a, np.float32)}),
            )
            for c, a in zip(self.configs, self.arenas)
        ]
        stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *per_entry)
        return MixtureParams(weights=jnp.asarray(self.weights), scenario=stacked)

    def draw(self, key: jax.Array, params: EnvParams) -> jax.Array:
        """() int32 entry index drawn from ``params.mix.weights``."""
        k = jax.random.fold_in(key, _PICK_TAG)
        w = params.mix.weights
        return jax.random.categorical(k, jnp.log(w / jnp.sum(w))).astype(jnp.int32)

    def generate(
        self, key: jax.Array, params: EnvParams, spec: ScenarioSpec | None = None
    ) -> tuple[World, Agents, Pedestrians]:
        """One world of a drawn entry (the env's ``Generator``; ``spec`` is ignored:
        each entry runs with its own spec and is padded to :attr:`spec`)."""
        e = self.draw(key, params)

        def branch(i: int):
            def run(key: jax.Array, params: EnvParams):
                world, agents, _ = self.generators[i](key, entry_params(params, i), self.specs[i])
                return pad_world(world, self.spec).replace(entry=jnp.int32(i)), agents

            return run

        world, agents = jax.lax.switch(e, [branch(i) for i in range(self.size)], key, params)
        return world, agents, empty_pedestrians(self.spec.max_pedestrians)


__all__ = [
    "ENV_WIDE",
    "MixtureParams",
    "Mixture",
    "entry_params",
    "mix_entries",
    "pad_world",
    "set_weights",
]
