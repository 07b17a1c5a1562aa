"""One controller interface for trained policies, classical baselines and user planners.

A controller is a pure function ``act(key, obs, state, params) -> action`` for one world
(jittable; evaluation vmaps it over worlds):

* ``key``: a PRNG key (stochastic controllers draw from it);
* ``obs``: (N, D) the agents' observations, exactly what a trained policy sees (after
  the configured sensor noise and latency);
* ``state``: the bare simulator's :class:`~jaxnav.sim.types.EnvState` (true positions,
  velocities, walls, pedestrians) — a classical planner reads it as a real robot reads
  its tracker and map; a learned policy ignores it;
* ``params``: the world's :class:`~jaxnav.sim.types.EnvParams` (with any domain
  randomization already drawn);
* returns the normalized action the env takes: (N, 2) in [-1, 1] (continuous) or (N,)
  int indices (discrete).

:func:`load_controller` turns what a user names on the command line (a run directory, a
``policy.npz``, ``baseline=NAME``) into a :class:`Loaded` controller plus the env config
the policy was trained with; :data:`BASELINES` is the registry of classical planners.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp

from jaxnav.config import ConfigError, EnvConfig, NetworkConfig, from_dict
from jaxnav.deploy import goal_frame
from jaxnav.deploy.dodge import DodgeSpec, dodge
from jaxnav.deploy.open_space import OpenSpaceSpec, open_space, pursue, pursuit_unsupported
from jaxnav.deploy.route import RouteSpec, carrot, pursuit_spec, rotate_in_place, turns_in_place
from jaxnav.deploy.velocity_filter import FilterSpec, filter_velocity, supports

Controller = Callable[[jax.Array, jax.Array, Any, Any], jax.Array]
# make(env) -> Controller for a bare NavEnv (baselines need its kinematics and layout)
ControllerFactory = Callable[[Any], Controller]


@dataclasses.dataclass
class Loaded:
    """A controller ready to evaluate.

    Attributes:
        name: how it is labelled in tables (``ppo``, ``orca``, the policy file's stem).
        make: builds the controller for the bare env of a suite.
        env: the env config that sets sensors, robot, observation and actions (the
            policy's own for trained policies; a suite's for baselines, None).
        obs_size: the observation size the policy expects (None for baselines).
        source: where it came from (a path, or ``baseline``).
        neighbor_start: for a set encoder of the neighbours (``network.neighbors``), where
            its slots start: it then takes any number of them (None otherwise).
        velocity_filter: the safety filter its actions pass through (policy.json's
            ``velocity_filter``, or the CLI's ``velocity_filter=``), None for none.
        goal_frame: the goal bearing (rad) of the frame its network runs in
            (:mod:`jaxnav.deploy.goal_frame`; policy.json's ``goal_frame``, or the CLI's
            ``goal_frame=``), None for the robot's own frame.
        open_space: when it drives straight to its goal instead of running its network
            (:mod:`jaxnav.deploy.open_space`; policy.json's ``open_space``, or the CLI's
            ``open_space=``), None for never.
        route: how it follows a global plan (:mod:`jaxnav.deploy.route`; the CLI's
            ``route=``): its goal is then the carrot on each episode's plan. None: it
            steers to its goal itself.
        policy_route: policy.json's ``route`` setting (``route=policy`` selects it),
            None without one.
        dodge: the predictive dodge its commands pass through
            (:mod:`jaxnav.deploy.dodge`; the CLI's ``dodge=``), fed the true discs as a
            perfect tracker would; None for none.
    """

    name: str
    make: ControllerFactory
    env: EnvConfig | None
    obs_size: int | None
    source: str
    neighbor_start: int | None = None
    velocity_filter: FilterSpec | None = None
    goal_frame: float | None = None
    open_space: OpenSpaceSpec | None = None
    route: RouteSpec | None = None
    policy_route: RouteSpec | None = None
    dodge: DodgeSpec | None = None

    def controller(self, env, plan: tuple | None = None) -> Controller:
        """Its controller for the bare ``env``: steering to the carrot on ``plan`` (one
        episode's ``(points (N, P, 2), valid (N, P))``, needed when it has a route), its
        network in the goal frame if it has one, straight to the goal where the way is
        clear if it has that rule, behind its velocity filter and its dodge if it has
        them."""
        act = self.make(env)
        if self.goal_frame is not None:
            act = goal_framed(act, env, self.goal_frame)
        if self.open_space is not None:  # inside the route: the way to the carrot
            act = open_spaced(act, env, self.open_space)
        if self.route is not None:
            if plan is None:
                raise ValueError(f"{self.name} follows a route: give each episode's plan")
            act = routed(act, env, plan, self.route)
        if self.velocity_filter is not None:
            act = filtered(act, env, self.velocity_filter)
        return act if self.dodge is None else dodged(act, env, self.dodge)

    def expected_size(self, env) -> int | None:
        """The observation size it takes in ``env`` (a bare or wrapped NavEnv)."""
        start = self.neighbor_start
        if start is not None and env.layout.slices["neighbors"][0] == start:
            return env.obs_size  # the same observation but for the number of neighbours
        return self.obs_size


def filtered(controller: Controller, env, spec: FilterSpec) -> Controller:
    """``controller`` with its actions passed through the velocity-obstacle filter
    (:mod:`jaxnav.deploy.velocity_filter`, the robot side's code run with jax.numpy)
    for the bare ``env``.

    Raises:
        ConfigError: ``velocity_filter`` for a robot that is not holonomic with
            continuous actions (the filter picks among body velocities).
    """
    return _after(controller, env, "velocity_filter", lambda *a: filter_velocity(*a, spec, jnp))


def dodged(controller: Controller, env, spec: DodgeSpec) -> Controller:
    """``controller`` with its commands passed through the predictive dodge
    (:mod:`jaxnav.deploy.dodge`, the robot side's code run with jax.numpy) for the bare
    ``env``. Its tracks are the world's pedestrians and the other robots, true positions
    and velocities in each robot's frame (a perfect tracker); its scan is the latest
    one, at the nominal beam angles (the robot does not know its mounting offset).

    Raises:
        ConfigError: ``dodge`` for a robot that is not a diff drive with continuous
            actions (it plans (v, omega) sequences).
    """
    from jaxnav.baselines.mpc import discs_now
    from jaxnav.sim.dynamics import command_from_action, speed_to_action
    from jaxnav.sim.geometry import to_frame
    from jaxnav.sim.raycast import beam_offsets

    if env.kind != "diff" or env.actions != "continuous":
        raise ConfigError(
            "dodge",
            f"needs a differential-drive robot with continuous actions (this env: "
            f"{env.kind}, {env.actions}): set dodge=off",
        )
    n = env.num_agents

    def act(key, obs, state, params):
        a, rp, peds = state.agents, params.robot, state.peds
        norm_act = controller(key, obs, state, params)
        if n == 1 and peds.pos.shape[0] == 0:
            return norm_act  # nothing can ever be tracked: the dodge never acts
        cmd = command_from_action(norm_act, env.kind, env.actions, a.max_v, rp.min_v, rp.max_w)
        angles = beam_offsets(env.num_beams, params.lidar.fov)
        ranges = state.scans[:, -1]  # (N, B) m
        points = ranges[..., None] * jnp.stack([jnp.cos(angles), jnp.sin(angles)], -1)
        # every disc (pedestrians, then robots) in every robot's frame, itself left out
        pos, vel, rad, mask = discs_now(env, state)
        rel = jax.vmap(lambda p, th: to_frame(pos - p, th))(a.pos, a.theta)
        rel_v = jax.vmap(lambda th: to_frame(vel, th))(a.theta)
        discs = jnp.concatenate([rel, rel_v, jnp.broadcast_to(rad, rel.shape[:2])[..., None]], -1)
        m = peds.pos.shape[0]
        not_self = jnp.concatenate([jnp.ones((n, m), bool), ~jnp.eye(n, dtype=bool)], 1)
        others = mask[None] & not_self
        # dt static: it sets the number of steps
        limits = (rp.min_v, rp.max_w, rp.max_acc_v, rp.max_acc_w, float(env.cfg.dt))
        goal = to_frame(a.goal - a.pos, a.theta)
        out, _ = dodge(
            cmd,
            a.vel,
            goal,
            points,
            ranges < params.lidar.max_range,
            discs,
            others,
            a.radius,
            a.max_v,
            limits,
            params.goal_tolerance,
            spec,
            jnp,
        )
        a0 = speed_to_action(out[:, 0], rp.min_v, a.max_v)
        return jnp.clip(jnp.stack([a0, out[:, 1] / rp.max_w], -1), -1.0, 1.0)

    return act


def open_spaced(controller: Controller, env, spec: OpenSpaceSpec) -> Controller:
    """``controller`` replaced by the go-to-goal command wherever the way to the goal is
    clear (:mod:`jaxnav.deploy.open_space`, the robot side's code run with jax.numpy),
    for the bare ``env``: straight at it for a holonomic robot, the pursuit arc
    (:func:`~jaxnav.deploy.open_space.pursue`) for a diff drive.

    Raises:
        ConfigError: ``open_space`` for a robot without continuous actions, or a diff
            drive with a detour.
    """
    if env.kind != "diff":
        return _after(controller, env, "open_space", lambda *a: open_space(*a, spec, jnp))
    why = pursuit_unsupported(env.actions, spec)
    if why:
        raise ConfigError("open_space", f"{why}: set open_space=off")

    def act(key, obs, state, params):
        return pursued(obs, controller(key, obs, state, params), env, params, spec)

    return act


def pursued(obs, action, env, params, spec: OpenSpaceSpec):
    """Diff-drive ``action`` (N, 2) for ``obs`` (N, D) of the bare ``env``, replaced by the
    pursuit arc's command where the way is clear (:func:`jaxnav.deploy.open_space.pursue`
    with jax.numpy, the robot's limits and the lidar of ``params``)."""
    from jaxnav.sim.raycast import beam_offsets

    angles = beam_offsets(env.num_beams, params.lidar.fov)
    rp, slices, max_range = params.robot, env.layout.slices, params.lidar.max_range
    limits = (rp.min_v, rp.max_w, rp.max_acc_w)
    return pursue(obs, action, slices, angles, max_range, spec, *limits, jnp)[0]


def _after(controller: Controller, env, section: str, edit) -> Controller:
    """``controller`` with its actions edited by ``edit(obs, action, slices, beam_angles,
    max_range) -> (action, flags)``, a deploy-time section (``section``) that needs a
    holonomic robot with continuous actions."""
    from jaxnav.sim.raycast import beam_offsets

    if not supports(env.kind, env.actions):
        raise ConfigError(
            section,
            f"needs a holonomic robot with continuous actions (this env: {env.kind}, "
            f"{env.actions}): set {section}=off",
        )
    slices = env.layout.slices

    def act(key, obs, state, params):
        a = controller(key, obs, state, params)
        angles = beam_offsets(env.num_beams, params.lidar.fov)
        return edit(obs, a, slices, angles, params.lidar.max_range)[0]

    return act


def goal_framed(controller: Controller, env, bearing: float) -> Controller:
    """``controller`` run on observations turned into the goal frame of ``bearing`` (rad)
    and its actions turned back (:mod:`jaxnav.deploy.goal_frame`, the robot side's code
    run with jax.numpy), for the bare ``env``.

    Raises:
        ConfigError: ``goal_frame`` for a robot that is not holonomic with continuous
            actions and a full-circle lidar.
    """
    why = goal_frame.unsupported(env.kind, env.actions, env.cfg.lidar.fov)
    if why:
        raise ConfigError("goal_frame", f"{why}: set goal_frame=off")
    slices, beams = env.layout.slices, env.num_beams

    def act(key, obs, state, params):
        net = lambda x: controller(key, x, state, params)
        return goal_frame.in_goal_frame(net, obs, slices, beams, bearing, jnp)

    return act


def routed(controller: Controller, env, plan: tuple, spec: RouteSpec) -> Controller:
    """``controller`` given the carrot on ``plan`` (``(points (N, P, 2), valid (N, P))``,
    world frame) as its goal (:mod:`jaxnav.deploy.route`, the robot side's code run with
    jax.numpy), for the bare ``env``: in the observation (what a policy reads) and in the
    state's agents (what the classical planners read). The carrot is placed from the
    true pose (a localized robot) and the observation's scan; the observation's goal
    error (odometry noise) is carried over to it.

    Raises:
        ConfigError: ``route`` for a policy that hides the returns beyond its goal (it
            would hide them beyond the real goal, not the carrot).
    """
    from jaxnav.deploy.observation import wrap_angle
    from jaxnav.sim.dynamics import speed_to_action
    from jaxnav.sim.geometry import norm, to_frame
    from jaxnav.sim.raycast import beam_offsets

    if env.cfg.observation.hide_beyond_goal > 0:
        raise ConfigError(
            "route",
            "a policy that hides the returns beyond its goal cannot follow a plan here "
            "(they are hidden beyond the real goal): set route=off",
        )
    points, valid = plan
    turns = turns_in_place(spec, env.kind, env.actions == "continuous")
    pursuit = pursuit_spec(spec, env.kind, env.actions == "continuous")
    g = env.layout.slices["goal"][0]
    lo, hi = env.layout.slices["lidar"]
    beams = env.num_beams

    def goal_features(target, a):
        rel = to_frame(target - a.pos, a.theta)
        return norm(rel), jnp.arctan2(rel[:, 1], rel[:, 0])

    def act(key, obs, state, params):
        a = state.agents
        scan = obs[:, lo:hi].reshape(obs.shape[0], -1, beams)[:, -1] * params.lidar.max_range
        angles = beam_offsets(beams, params.lidar.fov)
        width = a.radius + spec.scan_margin
        c, beyond = carrot(
            points,
            valid,
            a.pos,
            a.theta,
            scan,
            angles,
            width,
            spec.lookahead,
            jnp,
            deviation=spec.deviation,
        )
        d_true, b_true = goal_features(a.goal, a)
        d_c, b_c = goal_features(c, a)
        d_c = d_c + beyond  # the way left to the goal, through the carrot
        # the sensed goal's error, carried over: the carrot is sensed as the goal is
        d_c = jnp.maximum(d_c + obs[:, g] - d_true, 0.0)
        b_c = b_c + jnp.arctan2(obs[:, g + 2], obs[:, g + 1]) - b_true
        feats = jnp.stack([d_c, jnp.cos(b_c), jnp.sin(b_c)], axis=-1)
        state = state.replace(agents=a.replace(goal=c))
        seen = obs.at[:, g : g + 3].set(feats)
        action = controller(key, seen, state, params)
        if pursuit is not None:  # the arc to the carrot where its way is clear
            action = pursued(seen, action, env, params, pursuit)
        if not turns:
            return action
        stop = speed_to_action(0.0, params.robot.min_v, a.max_v)
        return rotate_in_place(action, wrap_angle(b_c), spec.rotate, stop, jnp)

    return act


def from_policy_fn(fn: Callable[[jax.Array], jax.Array]) -> Controller:
    """A controller from an observation-only policy ``fn(obs (N, D)) -> action``."""
    return lambda key, obs, state, params: fn(obs)


# -- baselines ---------------------------------------------------------------------------
def _straight(env) -> Controller:
    from jaxnav.baselines.greedy import greedy_action

    return lambda key, obs, state, params: greedy_action(env, obs)


def _orca(env) -> Controller:
    from jaxnav.baselines.orca import orca_controller

    return orca_controller(env)


def _dwa(env) -> Controller:
    from jaxnav.baselines.dwa import dwa_controller

    return dwa_controller(env)


def _mpc(env) -> Controller:
    from jaxnav.baselines.mpc import mpc_controller

    return mpc_controller(env)


def _mpc_cv(env) -> Controller:
    from jaxnav.baselines.mpc import mpc_controller

    return mpc_controller(env, predict="constant")


def _stand(env) -> Controller:
    """Every robot commands zero speed (a diff-drive robot whose ``min_v`` > 0: its
    slowest), never turning: what a world does to a robot that does nothing, e.g. how
    often a crowd walks into it."""
    from jaxnav.sim.dynamics import speed_to_action

    def act(key, obs, state, params):
        n = env.num_agents
        if env.actions != "continuous":  # the table row nearest to a standstill
            return jnp.full((n,), jnp.argmin(jnp.sum(env.table**2, axis=-1)), jnp.int32)
        if env.kind != "diff":
            return jnp.zeros((n, 2))
        a0 = speed_to_action(jnp.zeros(n), params.robot.min_v, state.agents.max_v)
        return jnp.stack([jnp.clip(a0, -1.0, 1.0), jnp.zeros(n)], axis=-1)

    return act


BASELINES: dict[str, ControllerFactory] = {
    "straight": _straight,
    "orca": _orca,
    "dwa": _dwa,
    "stand": _stand,
    "mpc": _mpc,
    "mpc-cv": _mpc_cv,
}


def register_baseline(name: str, make: ControllerFactory) -> None:
    """Add a controller that ``baseline=NAME`` selects (``make(bare_env) -> act``)."""
    BASELINES[name] = make


# -- trained policies --------------------------------------------------------------------
def _actor_module(kind: str, net_cfg, layout, num_actions: int | None):
    from jaxnav.networks import (
        CategoricalActor,
        DeterministicActor,
        GaussianActor,
        TanhGaussianActor,
        encoder_kwargs,
    )

    enc = encoder_kwargs(net_cfg, layout)
    modules = {
        "categorical": lambda: CategoricalActor(num_actions, enc),
        "tanh_gaussian": lambda: TanhGaussianActor(2, enc),
        "deterministic_tanh": lambda: DeterministicActor(2, enc),
        "gaussian": lambda: GaussianActor(2, enc),
        "gaussian_disc": lambda: GaussianActor(2, enc),
    }
    if kind not in modules:  # load_policy refuses unknown heads first
        raise ConfigError("policy", f"no actor network for the policy head {kind!r}")
    return modules[kind]()


def _policy_file(path: Path) -> Loaded:
    """A ``policy.npz``, labelled by its stem, or an exported ``policy.npz`` by the folder
    it is in (the run's or the shipped policy's name)."""
    from flax import traverse_util

    from jaxnav.deploy.policy import PolicyFileError, load_policy
    from jaxnav.networks.distributions import deterministic_action
    from jaxnav.sim.observation import ObsLayout

    try:
        pol = load_policy(path)
    except (PolicyFileError, OSError, ValueError) as e:
        raise ConfigError("policy", str(e).splitlines()[0]) from None
    meta = pol.meta
    # the env the policy was trained in: policy.json (since format 2 with "env"), else
    # the run's config.yaml beside the file
    beside = path.parent / "config.yaml"
    if "env" in meta:
        env_cfg = from_dict(EnvConfig, meta["env"], "policy.json env")
    elif beside.exists():
        from jaxnav.config import load_config

        env_cfg = load_config(beside).env
    else:
        raise ConfigError(
            "policy",
            f"{path.with_suffix('.json')} does not record its env config and no config.yaml "
            "is beside it: pass the run directory, or re-export with python -m jaxnav.export",
        )
    net_cfg = from_dict(
        NetworkConfig,
        {k: v for k, v in meta["network"].items() if k not in ("policy", "head_rule")},
        "network",
    )
    kind = meta["network"]["policy"]
    o = meta["observation"]
    layout = ObsLayout(o["num_beams"], o["frame_stack"], o["num_neighbors"])
    table = meta["action"]["table"]
    module = _actor_module(kind, net_cfg, layout, None if table is None else len(table))
    w = pol.w
    params = {
        "params": traverse_util.unflatten_dict(
            {
                tuple(k.split("/")[1:]): jnp.asarray(v)
                for k, v in w.items()
                if k.startswith("actor/")
            }
        )
    }
    clip, eps = pol._clip, pol._eps
    start = pol._nstart if pol._set else None

    def make(env) -> Controller:
        mean, var = jnp.asarray(w["obs_mean"]), jnp.asarray(w["obs_var"])
        if start is not None:  # the identity normalizer over however many slots
            d = env.obs_size
            mean, var = _resized(mean, start, d, 0.0), _resized(var, start, d, 1.0)

        def act(key, obs, state, env_params):
            x = jnp.clip((obs - mean) / jnp.sqrt(var + eps), -clip, clip)
            return deterministic_action(kind, module.apply(params, x))

        return act

    name = path.parent.name if path.stem == "policy" and path.parent.name else path.stem
    return Loaded(
        name,
        make,
        env_cfg,
        pol.obs_dim,
        str(path),
        start,
        pol.velocity_filter,
        pol.goal_frame,
        pol.open_space,
        policy_route=pol.route,
    )


def _resized(x: jax.Array, start: int, size: int, fill: float) -> jax.Array:
    """The first ``start`` values of ``x`` (D,) padded with ``fill`` to ``size``."""
    return jnp.concatenate([x[:start], jnp.full((size - start,), fill, x.dtype)])


def _run_dir(path: Path, checkpoint: str) -> Loaded:
    from jaxnav.run_dir import load_run

    cfg, env, algo, state = load_run(path, checkpoint)
    first = jax.tree_util.tree_map(lambda x: x[0], state)  # seed train.seed
    actor, stats = algo.policy_params(first)

    start = None if cfg.network.neighbors == "flat" else env.layout.slices["neighbors"][0]

    def make(bare) -> Controller:
        s = stats
        if start is not None and bare.obs_size != env.obs_size:  # other neighbour count
            d = bare.obs_size
            s = s.replace(mean=_resized(s.mean, start, d, 0.0), var=_resized(s.var, start, d, 1.0))
        return from_policy_fn(lambda obs: algo.act(actor, s, obs))

    return Loaded(f"{cfg.algo}:{path.name}", make, cfg.env, env.obs_size, str(path), start)


def load_controller(policy: str = "", baseline: str = "", checkpoint: str = "latest") -> Loaded:
    """What ``policy=`` (a run directory, a ``policy.npz`` or a shipped policy's name such
    as ``multirobot-anyn``) or ``baseline=NAME`` names.

    Raises:
        ConfigError: naming ``policy`` / ``baseline`` for a missing file, an unreadable
            policy or an unknown baseline.
    """
    if bool(policy) == bool(baseline):
        raise ConfigError("policy", "give one of policy=RUN_DIR|PATH/policy.npz or baseline=NAME")
    if baseline:
        if baseline not in BASELINES:
            raise ConfigError(
                "baseline", f"unknown baseline {baseline!r} (known: {sorted(BASELINES)})"
            )
        return Loaded(baseline, BASELINES[baseline], None, None, "baseline")
    from jaxnav.deploy.policy import PolicyFileError
    from jaxnav.deploy.resolve import resolve_policy

    path = Path(policy).expanduser()
    if path.is_dir() and (path / "config.yaml").exists():
        return _run_dir(path, checkpoint)
    try:  # then what every policy path takes: a file, an export folder, a shipped name
        path = resolve_policy(policy)
    except PolicyFileError as e:
        if path.is_dir():
            raise ConfigError("policy", f"{path} is not a run directory (no config.yaml)") from None
        # resolve_policy's one line already starts "policy 'SPEC': ..."
        why = str(e).removeprefix("policy ")
        raise ConfigError("policy", f"{why}, or a run directory") from None
    if path.suffix != ".npz":
        raise ConfigError("policy", f"{path}: expected a run directory or a policy .npz file")
    return _policy_file(path)
