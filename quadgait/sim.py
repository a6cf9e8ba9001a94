"""The batched rollout: CPG + PD + feedback + physics, over time, for B sets at once.

Two engines run the same controller (:mod:`quadgait.controller`), chosen by
``SimConfig.engine``: ``"mjx"`` (the default, below) fuses it with ``mjx.step`` in one
jitted, vmapped function (float32); ``"mujoco"`` steps MuJoCo C physics (float64) for all
sets in parallel threads with the controller in NumPy between steps
(:mod:`quadgait.mujoco_engine`). Both return the same :class:`Rollout`.

One control update per physics step (Euler, dt = 1 ms by default): read the hip angles,
linear-joint lengths and leg loads from the MJX state, advance the CPG (Eqs. 1-7) with
the feedback (Eq. 10 and feed2), pick swing/stance (docs/model.md, reading 3), compute the
PD torques and forces (Eqs. 8-9), and step the physics. That step is the environment's,
``quadgait.env.make_env(...).step`` (:mod:`quadgait.env`, the public pure functions
``reset`` / ``step``), not a copy of it. ``jax.lax.scan`` runs it over time and
``jax.vmap`` over parameter sets (and body variants); the batch is one jitted call on
one device, or split over the CPU cores' devices with ``pmap`` (:mod:`quadgait.devices`).

Only what gait analysis needs is recorded, at ``record_interval`` over the final
``record_window`` seconds (:class:`Recording`); the MJX state history is never kept.
Memory per set: the MJX state (about :data:`STATE_BYTES_ESTIMATE` bytes while running)
plus :data:`RECORD_BYTES_PER_SAMPLE` bytes per recorded sample, e.g. 4 s at 2 ms ->
2000 samples -> 136 kB per set; 1024 sets -> 139 MB.

Faults stay local: a set whose state goes non-finite is frozen at its last finite state
and flagged ``diverged``; one whose trunk drops, tips over or touches the floor is
flagged ``fell`` (with the time). No operation mixes sets, so a faulty set cannot change
another's numbers.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from quadgait import cache, cpg, devices
from quadgait._choices import CPG_STARTS, ENGINES, LOAD_SIGNALS
from quadgait.body import Body, BodyBatch, default_body
from quadgait.errors import ConfigError, ParameterError
from quadgait.params import TABLE1, Params, batch_size, broadcast, take

__all__ = [
    "SimConfig",
    "Recording",
    "Rollout",
    "LOAD_SIGNALS",
    "CONTACT_FORCE_MIN",
    "RECORD_BYTES_PER_SAMPLE",
    "make_rollout",
    "simulate",
    "foot_loads",
    "ENGINES",
    "check_pd_stability",
    "joint_inverse_inertia",
]

# A foot counts as in contact when its normal force exceeds this: well below the
# 2 N weight of one leg's moving part, well above solver noise on an airborne foot.
CONTACT_FORCE_MIN = 0.5  # N
# Past this joint speed (rad/s or m/s) the state is treated as diverged: no leg of a
# cat-sized body moves at 1000 rad/s; MJX blows up to such values before it overflows.
DIVERGED_SPEED = 1.0e3
# Recorded per sample: contact (4 x 1 B), swing (4 x 1 B), load (4 x 4 B), trunk
# position (3 x 4 B), orientation (4 x 4 B), hip angles (4 x 4 B).
RECORD_BYTES_PER_SAMPLE = 4 + 4 + 4 * (4 + 3 + 4 + 4)
STATE_BYTES_ESTIMATE = 20_000  # one env's mjx.Data plus CPG state, float32 (measured ~17 kB)

# The mjx.Data fields one step integrates from (all others are recomputed from these).
_INTEGRATED = ("qpos", "qvel", "act", "qacc_warmstart", "time", "ctrl")


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static settings of a rollout (hashable: one compiled function per config and batch shape).

    Times in seconds. ``dt`` None keeps the model's timestep (1 ms for the bundled body).
    ``solver_iterations`` / ``ls_iterations`` None keep the model's (4 / 8).
    ``solver_tolerance`` None keeps the model's (1e-5 for the bundled body; MuJoCo's default
    1e-8 is out of float32's reach on a walk, where nearly every step then runs all Newton
    iterations); 0 stops no step on convergence (MJX still stops when the cost stops
    falling). It also sets the line search's tolerance.
    """

    duration: float = 8.0
    record_window: float = 4.0  # the final seconds that are recorded
    record_interval: float = 0.002  # seconds between recorded samples
    dt: float | None = None
    start: str = "random"  # CPG start state: "random" (from the set's seed) or "trot"
    load_signal: str = "foot_normal"  # docs/model.md, reading 5; see LOAD_SIGNALS
    solver_iterations: int | None = None
    ls_iterations: int | None = None
    solver_tolerance: float | None = None
    fall_height: float = 0.08  # trunk centre below this (m): fell (stance height 0.23 m)
    fall_tilt: float = math.radians(60.0)  # trunk tilted past this (rad): fell
    record_qpos: bool = False  # also record the full qpos (for rendering); off in sweeps
    engine: str = "mjx"  # physics engine, see ENGINES
    # How the CPG advances over a physics step (quadgait.cpg.INTEGRATORS). Exponential Euler: on the
    # reference sweep at 1 ms its stride periods lie a median 0.45 % from a 0.25 ms run, explicit Euler's
    # 0.89 % (4 Euler substeps 0.78 %), at the cost of explicit Euler (experiments/engine_check.py).
    cpg_integrator: str = "exponential"
    cpg_substeps: int = 1  # CPG steps per physics step (feedback held over the physics step)
    # Which CPG output picks swing (cpg.SWING_RULES): y_f > y_e (docs/model.md, reading 3) or y_f > 0.
    swing_rule: str = "flexor_over_extensor"
    warmstart: bool = True  # mujoco engine: carry each set's solver warmstart from step to step

    def timestep(self, body: Body) -> float:
        return float(self.dt) if self.dt is not None else body.timestep

    def steps(self, body: Body) -> tuple[int, int, int]:
        """(steps before the window, steps per sample, samples).

        The duration is rounded to a whole number of record intervals.
        """
        dt = self.timestep(body)
        every = max(1, int(round(self.record_interval / dt)))
        blocks = max(1, int(round(self.duration / (dt * every))))  # duration rounded to whole intervals
        samples = min(int(round(self.record_window / (dt * every))), blocks)
        return (blocks - samples) * every, every, samples

    def validate(self, body: Body | None = None) -> SimConfig:
        """Refuse bad settings with a message naming the field."""
        body = body or default_body()
        for name in ("duration", "record_window", "record_interval", "fall_tilt"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a positive number of seconds, got {v!r}")
        if self.dt is not None and not (math.isfinite(self.dt) and 0 < self.dt <= 0.01):
            raise ConfigError(f"dt must be in (0, 0.01] s, got {self.dt!r}")
        if not math.isfinite(self.fall_height):
            raise ConfigError(f"fall_height must be finite, got {self.fall_height!r}")
        dt = self.timestep(body)
        if self.duration < dt:
            raise ConfigError(f"duration {self.duration} s is shorter than one step ({dt} s)")
        if self.record_interval < dt * 0.999:
            raise ConfigError(f"record_interval {self.record_interval} s is shorter than dt ({dt} s)")
        if self.record_window > self.duration + 1e-12:
            raise ConfigError(
                f"record_window {self.record_window} s is longer than duration {self.duration} s"
            )
        if self.start not in CPG_STARTS:
            raise ConfigError(f"start must be one of {', '.join(CPG_STARTS)}, got {self.start!r}")
        if self.load_signal not in LOAD_SIGNALS:
            raise ConfigError(
                f"load_signal must be one of {', '.join(LOAD_SIGNALS)}, got {self.load_signal!r}"
            )
        for name in ("solver_iterations", "ls_iterations"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int) and v >= 1):
                raise ConfigError(f"{name} must be a positive integer, got {v!r}")
        v = self.solver_tolerance
        if v is not None and not (
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0
        ):
            raise ConfigError(f"solver_tolerance must be a finite number >= 0, got {v!r}")
        if self.steps(body)[2] < 1:
            raise ConfigError("record_window holds no sample: make it longer than record_interval")
        if self.engine not in ENGINES:
            raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.swing_rule not in cpg.SWING_RULES:
            raise ConfigError(f"swing_rule must be one of {', '.join(cpg.SWING_RULES)}, got {self.swing_rule!r}")
        if self.cpg_integrator not in cpg.INTEGRATORS:
            raise ConfigError(
                f"cpg_integrator must be one of {', '.join(cpg.INTEGRATORS)}, got {self.cpg_integrator!r}"
            )
        v = self.cpg_substeps
        if not (isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 64):
            raise ConfigError(f"cpg_substeps must be an integer in [1, 64], got {v!r}")
        if not isinstance(self.warmstart, bool):
            raise ConfigError(f"warmstart must be True or False, got {self.warmstart!r}")
        return self


class Recording(NamedTuple):
    """What one env records per sample (leading axes [..., S] for a rollout)."""

    contact: jax.Array  # bool [4]: foot load above CONTACT_FORCE_MIN
    swing: jax.Array  # bool [4]: CPG in swing by SimConfig.swing_rule (y_f > y_e by default)
    load: jax.Array  # [4] load signal (N)
    trunk_pos: jax.Array  # [3] world position of the trunk centre (m)
    trunk_quat: jax.Array  # [4] trunk orientation, MuJoCo quaternion (w, x, y, z)
    hip_angle: jax.Array  # [4] theta_i (rad)
    qpos: jax.Array  # [nq] full MuJoCo qpos when SimConfig.record_qpos, else [0]


cache.register_export_type(Recording)  # rollout results: saved programs (quadgait.cache.exported)


@dataclasses.dataclass(frozen=True)
class Rollout:
    """The result of :func:`simulate` for B sets, as NumPy arrays.

    ``recording`` fields have shape [B, S, ...] with samples ``record_dt`` apart, the
    first at ``record_start`` seconds. ``work`` is the actuators' absolute work from the
    first sample to the last (positive and negative work both cost, as in muscle), the
    interval of :meth:`distance`, for the cost of transport. ``fell_time`` / ``diverged_time`` are NaN where
    the event did not happen.
    """

    params: Params  # broadcast to [B]
    seeds: np.ndarray  # [B]
    recording: Recording
    fell: np.ndarray  # bool [B]
    fell_time: np.ndarray
    diverged: np.ndarray  # bool [B]
    diverged_time: np.ndarray
    work: np.ndarray  # [B] actuator work over the recording window (J), sum of |power|
    mass: np.ndarray  # [B] total body mass (kg)
    record_dt: float
    record_start: float
    config: SimConfig
    body_values: dict[str, np.ndarray]  # body parameters of the variants, [B] each
    wall_time: float  # seconds for the jitted call (compile included on a first call)
    env_steps: int  # B x steps

    @property
    def size(self) -> int:
        return int(self.seeds.shape[0])

    def distance(self) -> np.ndarray:
        """Distance run along the trunk's heading from the first sample to the last (m), [B].

        :func:`quadgait.gait.heading_distance`: yaw drift does not read as slowness.
        """
        from quadgait.gait import heading_distance

        return heading_distance(self.recording.trunk_pos, self.recording.trunk_quat)

    def cost_of_transport(self) -> np.ndarray:
        """Actuator work / (m g distance) over the window (both from the first sample to the last), [B].

        NaN where the trunk did not advance.
        """
        distance = self.distance()
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(distance > 1e-3, self.work / (self.mass * 9.81 * distance), np.nan)

    def speed(self) -> np.ndarray:
        """Mean forward speed along the trunk's heading over the recording window, m/s, [B]."""
        span = (self.recording.trunk_pos.shape[1] - 1) * self.record_dt
        return self.distance() / span if span > 0 else np.zeros(self.size)

    def speed_x(self) -> np.ndarray:
        """Mean world +x speed over the recording window, m/s, [B] (less than :meth:`speed` when the heading drifts)."""
        x = self.recording.trunk_pos[..., 0].astype(np.float64)
        span = (x.shape[1] - 1) * self.record_dt
        return (x[:, -1] - x[:, 0]) / span if span > 0 else np.zeros(self.size)


def foot_loads(body: Body, data: Any) -> tuple[jax.Array, jax.Array]:
    """Normal force on each foot [4] and on the trunk (scalar) from one env's MJX contacts.

    Pyramidal cone: a contact's normal force is the sum of its pyramid edge forces
    (MuJoCo's mju_decodePyramid); the slots' efc rows are static
    (:meth:`~quadgait.body.Body.contact_layout`), their geoms read from the contacts.
    """
    contact = data._impl.contact
    normal = jnp.sum(data._impl.efc_force[jnp.asarray(body.contact_layout())], axis=-1)  # [ncon]
    normal = jnp.where(contact.efc_address >= 0, normal, 0.0)
    geom = contact.geom  # [ncon, 2]
    on_foot = jnp.any(geom[:, :, None] == jnp.asarray(body.foot_geoms)[None, None, :], axis=1)  # [ncon, 4]
    feet = jnp.sum(jnp.where(on_foot, normal[:, None], 0.0), axis=0)
    trunk = jnp.sum(jnp.where(jnp.any(geom == body.trunk_geom, axis=1), normal, 0.0))
    return feet, trunk


def solver_options(config: SimConfig) -> dict[str, Any]:
    """The model options a config overrides (``opt`` field -> value): the same for both engines."""
    changes: dict[str, Any] = {}
    if config.solver_iterations is not None:
        changes["iterations"] = config.solver_iterations
    if config.ls_iterations is not None:
        changes["ls_iterations"] = config.ls_iterations
    if config.solver_tolerance is not None:
        changes["tolerance"] = changes["ls_tolerance"] = float(config.solver_tolerance)
    if config.dt is not None:
        changes["timestep"] = float(config.dt)
    return changes


def _configured_model(body: Body, config: SimConfig, model: Any) -> Any:
    opt = model.opt
    changes = {
        k: jnp.asarray(v, getattr(opt, k).dtype) if isinstance(v, float) else v
        for k, v in solver_options(config).items()
    }
    return model.replace(opt=opt.replace(**changes)) if changes else model


def _picker(index: np.ndarray):
    """``x[index]`` for a static index: a strided slice when the index steps evenly (no gather)."""
    index = np.asarray(index)
    steps = np.diff(index)
    if len(index) > 1 and np.all(steps == steps[0]) and steps[0] > 0:
        start, stop, stride = int(index[0]), int(index[-1]) + 1, int(steps[0])
        return lambda x: jax.lax.slice_in_dim(x, start, stop, stride)
    fixed = jnp.asarray(index)
    return lambda x: x[fixed]


def _placer(first: np.ndarray, second: np.ndarray, size: int):
    """A vector of ``size`` with ``a`` at ``first`` and ``b`` at ``second`` (static), zeros elsewhere, without a scatter."""
    order = np.concatenate([first, second])
    if np.array_equal(order, np.arange(size)):
        return lambda a, b: jnp.concatenate([a, b])
    source = np.full(size, len(order))  # index of a trailing zero
    source[order] = np.arange(len(order))
    fixed = jnp.asarray(source)
    return lambda a, b: jnp.concatenate([a, b, jnp.zeros(1, a.dtype)])[fixed]


def trunk_box(body: Body) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray] | None:
    """(position [3], rotation [3, 3], half sizes [3]) of the trunk's box geom in the trunk frame; None if not a box.

    Position None: at the trunk frame's origin; rotation None: aligned with it (the bundled body).
    """
    m, g = body.mj_model, body.trunk_geom
    if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
        return None
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(m.geom_quat[g], np.float64))
    rot = rot.reshape(3, 3)
    pos = np.asarray(m.geom_pos[g], np.float64)
    return (pos if np.any(pos != 0) else None, None if np.array_equal(rot, np.eye(3)) else rot,
            np.asarray(m.geom_size[g], np.float64))


def trunk_up_row(quat: Any) -> tuple[Any, Any, Any]:
    """World z of the trunk's x, y and z axes (the third row of its rotation) from the free joint's quaternion (w, x, y, z).

    MuJoCo keeps that quaternion normalised. Arrays [...] each; NumPy or JAX by the argument.
    """
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)


def lowest_corner(height: Any, up: tuple, pos: np.ndarray | None, rot: np.ndarray | None, half: np.ndarray) -> Any:
    """World z of the trunk box's lowest corner: the centre's height less sum_k |z of box axis k| x half_k.

    ``height`` is the trunk frame's z (qpos[2]), ``up`` :func:`trunk_up_row`, the box from
    :func:`trunk_box` (its axes are R(quat) R_geom). Both engines test falls with it, on the
    state after the step.
    """
    xp = cpg.namespace(height, up)
    r0, r1, r2 = up
    centre = height if pos is None else height + r0 * pos[0] + r1 * pos[1] + r2 * pos[2]
    drop = 0.0
    for k in range(3):
        axis_z = up[k] if rot is None else r0 * rot[0, k] + r1 * rot[1, k] + r2 * rot[2, k]
        drop = drop + xp.abs(axis_z) * half[k]
    return centre - drop


def make_rollout(body: Body, config: SimConfig, variant_keys: tuple[int, ...] = ()):
    """A jitted ``rollout(params, seeds, variant_leaves, home_qpos) -> (Recording, fell_step, diverged_step, work, mass)``.

    ``fell_step`` / ``diverged_step`` are int32 step counts (-1: did not happen).

    The whole batch on one device; :func:`simulate` splits it over the CPU cores
    (:mod:`quadgait.devices`).

    ``params`` fields are [B]; ``seeds`` int [B]; ``variant_leaves`` maps the leaf
    indices ``variant_keys`` of the body's MJX model to [B, ...] stacks (see
    :class:`~quadgait.body.BodyBatch`); ``home_qpos`` [B, nq] are the start postures.
    Each set runs the environment's step (:func:`quadgait.env.make_env`), vmapped.
    """
    return jax.jit(_batched_rollout(body, config, variant_keys))


def _batched_rollout(body: Body, config: SimConfig, variant_keys: tuple[int, ...]):
    """The vmapped (not yet jitted) rollout of :func:`make_rollout`: per set, ``env.reset`` and a
    ``lax.scan`` of ``env.step`` (:func:`quadgait.env.make_env`) recording ``env.record``."""
    from quadgait.env import make_env  # quadgait.env builds on this module

    config = config.validate(body)
    pre, every, samples = config.steps(body)
    blocks = pre // every + samples
    flat, treedef = jax.tree_util.tree_flatten(body.mjx_model)

    def one(params: Params, seed: jax.Array, leaves: dict[int, jax.Array], home: jax.Array,
            profile: Any = None):
        model_flat = list(flat)
        for i in variant_keys:
            model_flat[i] = leaves[i]
        model = jax.tree_util.tree_unflatten(treedef, model_flat)
        # The env's step is the fused step (controller -> mjx.step, quadgait.env.make_env),
        # with the config's solver options applied to the variant's model.
        env = make_env(params, body, config, model=model, home_qpos=home, profile=profile)
        state = env.reset(jax.random.key(seed))

        # One loop over blocks of `every` steps, recording after each block into a
        # buffer that holds only the final `samples` blocks: the fused step is traced
        # once, and no state history is kept. Blocks before the window write slot 0,
        # which the window's first block then overwrites: no branch in the loop (a
        # lax.cond here cost 11 % of the rollout's speed, B = 256, side by side).
        buffer = jax.tree_util.tree_map(
            lambda x: jnp.zeros((samples,) + x.shape, x.dtype), jax.eval_shape(env.record, state)
        )

        def block(carry, i):
            s, buf = carry
            j = i - (blocks - samples)  # the sample index; < 0 before the window
            # Work from the first sample on (j >= 1): the interval of the distance it is divided by.
            s = jax.lax.fori_loop(0, every, lambda _, x: env.step(x, j >= 1), s)
            slot = jnp.maximum(j, 0)
            buf = jax.tree_util.tree_map(
                lambda bb, r: jax.lax.dynamic_update_index_in_dim(bb, r, slot, 0), buf, env.record(s)
            )
            return (s, buf), None

        (state, rec), _ = jax.lax.scan(block, (state, buffer), jnp.arange(blocks))
        mass = jnp.sum(env.model.body_mass)
        return rec, state.fell_time, state.diverged_time, state.work, mass

    return jax.vmap(one)


class _Runner:
    """The batched rollout of one (body, config, variant keys), made ready per argument shape.

    Per shape, a jitted call (one device) and a pmapped one (a part per device) of the
    same program: the saved ``jax.export`` program when the compilation cache is on
    (:func:`quadgait.cache.exported`: no tracing in a new process), else the traced one.
    """

    def __init__(self, body: Body, config: SimConfig, variant_keys: tuple[int, ...]) -> None:
        batched = _batched_rollout(body, config, variant_keys)
        self.keys = variant_keys

        # Leaves as a tuple: jax.export keys dicts by str only. A profile (parameters over time) may follow.
        def program(params, seeds, leaves: tuple, home, *profile):
            return batched(params, seeds, dict(zip(variant_keys, leaves)), home, *profile)

        self.program = program
        self.key = ("quadgait.sim rollout", body.xml_hash, repr(config), variant_keys)
        self._ready: dict[Any, tuple[Any, Any]] = {}

    def _flat(self, args: Any) -> Any:
        params, seeds, leaves, home, *profile = args  # (a Profile after them: parameters over time)
        return (params, seeds, tuple(leaves[k] for k in self.keys), home, *profile)

    def calls(self, args: Any) -> tuple[Any, Any]:
        """(jitted, pmapped) for arguments ``(params, seeds, leaves, home)`` shaped like ``args`` (one device's part)."""
        flat_args = self._flat(args)
        leaves, tree = jax.tree_util.tree_flatten(flat_args)
        shape = (tree, tuple((np.shape(x), str(x.dtype)) for x in leaves))
        if shape not in self._ready:
            program = cache.exported(self.program, flat_args, self.key) or self.program
            single, parallel = jax.jit(program), jax.pmap(program)
            self._ready[shape] = (lambda *a: single(*self._flat(a)), lambda *a: parallel(*self._flat(a)))
        return self._ready[shape]


def joint_inverse_inertia(model: mujoco.MjModel, body: Body, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(hip, knee) diagonal of the inverse joint-space inertia M^-1 at ``qpos``, [4] each (1/(kg m^2), 1/kg).

    1 / (M^-1)_ii is the inertia a joint's own torque meets with the rest of the body free
    (armature included): the mass m of the explicit PD limit in :func:`check_pd_stability`.
    """
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_forward(model, d)
    inv = np.zeros(model.nv)
    for i in np.concatenate([body.hip_dof, body.knee_dof]):
        e = np.zeros((1, model.nv))
        e[0, i] = 1.0
        x = np.zeros((1, model.nv))
        mujoco.mj_solveM(model, d, x, e)
        inv[i] = x[0, i]
    return inv[body.hip_dof], inv[body.knee_dof]


@functools.lru_cache(maxsize=256)
def _inverse_inertia(body: Body, values: tuple[tuple[str, float], ...], knee: float) -> tuple[float, float]:
    """Largest hip and knee (M^-1)_ii of a body variant in its start posture with every knee at length ``knee``."""
    from quadgait.body import variant_model

    model = variant_model(body, dict(values)) if values else body.mj_model
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    qpos = np.array(model.key_qpos[key] if key >= 0 else model.qpos0)
    qpos[body.knee_qpos] = knee
    hip, knee_inv = joint_inverse_inertia(model, body, qpos)
    return float(np.max(hip)), float(np.max(knee_inv))


def check_pd_stability(params: Params, body: Body, config: SimConfig, body_values: dict | None = None) -> None:
    """Refuse PD gains past the explicit-Euler stability limit of the time step (one line, naming the gain).

    The PD law (Eqs. 8-9) is evaluated at the start of a step and the physics integrates
    semi-implicit Euler, so a joint of inertia m under gains Kp, Kv at step h is stable
    only while a = h Kv / m < 2 and h^2 Kp / m + 2 a < 4 (the eigenvalues of one step of
    m x'' = -Kp x - Kv x'). m is 1 / (M^-1)_ii (:func:`joint_inverse_inertia`) in the
    start posture with the knees at the phase's target length l_d (the hip's inertia falls
    with a shorter leg: 0.0085 kg m^2 at 0.13 m, 0.0049 at 0.057 m for the bundled body),
    per body variant, each set against its own body. Past the limit a set diverges within
    a few steps; this check names the gain instead.
    """
    h = config.timestep(body)
    size = batch_size(params) or 1
    names = sorted(body_values or {})
    keys = [tuple((n, float(np.asarray(body_values[n])[i])) for n in names) for i in range(size)] if names else [()] * size
    for phase, label in (("swing", "sw"), ("stance", "st")):
        lengths = np.broadcast_to(np.asarray(getattr(params, f"knee_target_{phase}"), np.float64), (size,))
        # (hip, knee) inverse inertia of each set in this phase's posture, [B, 2]
        inverse = np.asarray([_inverse_inertia(body, keys[i], round(max(float(lengths[i]), 0.0), 4))
                              for i in range(size)])
        for column, joint, unit in ((0, "hip", "kg m^2"), (1, "knee", "kg")):
            kv = np.broadcast_to(np.asarray(getattr(params, f"{joint}_kd_{phase}"), np.float64), (size,))
            kp = np.broadcast_to(np.asarray(getattr(params, f"{joint}_kp_{phase}"), np.float64), (size,))
            inv = inverse[:, column]
            a, b = h * kv * inv, h * h * kp * inv
            bad = np.nonzero((a >= 2) | (b + 2 * a >= 4))[0]
            if bad.size:
                i = int(bad[0])
                raise ParameterError(
                    f"Kv_{joint}_{label}={kv[i]:g}, Kp_{joint}_{label}={kp[i]:g} are past the explicit PD limit "
                    f"at dt={h:g} s: h*Kv/m={a[i]:.3g} (must be < 2) and h^2*Kp/m + 2*h*Kv/m={b[i] + 2 * a[i]:.3g} "
                    f"(must be < 4), m={1 / inv[i]:.3g} {unit} with l_d_{label}={lengths[i]:g} m; lower the gains or dt"
                )


@functools.lru_cache(maxsize=16)
def _compiled(body: Body, config: SimConfig, variant_keys: tuple[int, ...]) -> _Runner:
    return _Runner(body, config, variant_keys)


def simulate(
    params: Params = TABLE1,
    *,
    seeds: int | Sequence[int] | np.ndarray | None = None,
    body: Body | BodyBatch | None = None,
    config: SimConfig = SimConfig(),
    validate: bool = True,
    profile: Any = None,
) -> Rollout:
    """Run B parameter sets (fields scalar or [B]) in one batched call of ``config.engine``.

    ``seeds`` (int or [B]; default 0 for every set) draws each set's random CPG start,
    so a set's numbers do not depend on its place in the batch. ``body`` is a
    :class:`~quadgait.body.Body` (all sets) or a :class:`~quadgait.body.BodyBatch` of
    size B or 1. ``validate=False`` skips the parameter check (for fault-isolation
    tests: a NaN set is then flagged ``diverged``) and the PD stability check
    (:func:`check_pd_stability`).

    ``profile`` (:class:`quadgait.profile.Profile`, times and values [B, K]): model parameters
    that vary over time, evaluated before every control update (:mod:`quadgait.ramp`). Its
    parameters' constant values are ignored. A profile whose values do not change in time is
    folded into the constant parameters: the constant path, bit for bit.
    """
    body = body if body is not None else default_body()
    variants = body if isinstance(body, BodyBatch) else None
    base = variants.base if variants else body
    if validate:
        params.validate()
    config = config.validate(base)
    seed_arr = np.atleast_1d(np.asarray(0 if seeds is None else seeds))
    if seed_arr.ndim != 1 or not np.issubdtype(seed_arr.dtype, np.integer):
        raise ParameterError("seeds must be an integer or a 1-D list of integers")
    if np.any(seed_arr < 0) or np.any(seed_arr >= 2**32):
        raise ParameterError("seeds must be in [0, 2**32)")
    sizes = {
        "parameter sets": batch_size(params) or 1,
        "seeds": len(seed_arr),
        "body variants": variants.size if variants is not None else 1,
    }
    size = max(sizes.values())
    for what, n in sizes.items():
        if n not in (1, size):
            shown = ", ".join(f"{k} {v}" for k, v in sizes.items())
            raise ParameterError(f"batch sizes disagree ({shown}): each must be 1 or the same B")
    p = broadcast(params if (batch_size(params) or 1) == size else take(params, 0), size)
    seed_arr = np.broadcast_to(seed_arr, (size,)).astype(np.uint32)
    if profile is not None:
        from quadgait.profile import fold_constant, validate_profile

        p, profile = fold_constant(p, validate_profile(profile, size))

    if variants is not None:
        keys = tuple(sorted(variants.leaves))
        reps = size if variants.size == 1 else 1
        leaves = {i: jnp.repeat(v, reps, axis=0) for i, v in variants.leaves.items()}
        home = np.repeat(variants.home_qpos, reps, axis=0)
        body_values = {k: np.repeat(v, reps) for k, v in variants.values.items()}
    else:
        keys, leaves, body_values = (), {}, {}
        home = np.broadcast_to(base.home_qpos, (size, base.home_qpos.shape[0]))

    if validate:
        check_pd_stability(p, base, config, body_values)
        if profile is not None:  # the gains at every knot
            from quadgait.profile import at_knots

            check_pd_stability(at_knots(p, profile), base, config,
                               {k: np.repeat(v, profile.times.shape[1]) for k, v in body_values.items()})
    start = time.perf_counter()
    if config.engine == "mujoco":
        from quadgait import mujoco_engine

        rec, fell_step, div_step, work, mass = mujoco_engine.run(base, config, p, seed_arr, body_values, home,
                                                                 profile=profile)
    else:
        runner = _compiled(base, config, keys)
        args = (p, seed_arr, leaves, np.asarray(home, np.float32))
        if profile is not None:  # float32 like the rest of the fused step
            args += (type(profile)(profile.times.astype(np.float32),
                                   {k: v.astype(np.float32) for k, v in profile.values.items()}),)
        _, part, _ = devices.layout(size)
        single, parallel = runner.calls(jax.tree_util.tree_map(lambda x: x[:part], args))
        rec, fell_step, div_step, work, mass = devices.map_batch(single, parallel, args, size)
    wall = time.perf_counter() - start
    pre, every, samples = config.steps(base)
    dt = config.timestep(base)
    fell_step, div_step = np.asarray(fell_step, np.int64), np.asarray(div_step, np.int64)
    return Rollout(
        params=p,
        seeds=seed_arr,
        recording=rec,
        fell=fell_step >= 0,
        fell_time=np.where(fell_step >= 0, fell_step * dt, np.nan),
        diverged=div_step >= 0,
        diverged_time=np.where(div_step >= 0, div_step * dt, np.nan),
        work=np.asarray(work, np.float64),
        mass=np.asarray(mass, np.float64),
        record_dt=every * dt,
        record_start=(pre + every) * dt,
        config=config,
        body_values=body_values,
        wall_time=wall,
        env_steps=size * (pre + every * samples),
    )
