"""The MuJoCo C engine: float64 physics for all B sets in parallel threads, the one controller in NumPy.

``SimConfig(engine="mujoco")``. The batch is split into one contiguous part per core, each
run by its own Python thread. Each physics step of a part is one ``mujoco.rollout`` call,
one step long, on that thread (its C loop sets each set's state, steps it, and copies the
new state and sensors out, with the GIL released); between calls the controller
(:mod:`quadgait.model.controller`, the same functions the fused MJX step traces) runs on all the
part's sets at once in NumPy, float64.

- Foot loads come from one touch sensor per foot (a sphere site 1.5 x the foot's radius
  around it: the normal force of the foot's contacts, as the MJX engine's
  :func:`quadgait.engines.common.foot_loads`), the knee axial load from ``actuatorfrc`` sensors; a
  touch sensor over the trunk's geom adds trunk-floor contact to the fall test. The
  sensors are added to a copy of the body (:func:`engine_model`); the MJX model stays
  without them.
- Solver warmstart: the thread pool's data is shared between sets, and the rollout state
  excludes ``qacc_warmstart``. With ``SimConfig.warmstart`` (default) each set keeps its
  own: Euler with eulerdamp off advances qvel += h qacc and saves qacc as the next
  warmstart, so it is recovered as (qvel' - qvel) / h per set (to float64 rounding) and
  passed back in. Without it every step's solver starts from zero. Either way a set's
  numbers do not depend on its place in the batch or the threads.
- MuJoCo's auto-reset on a bad acceleration is disabled, so a diverging set goes
  non-finite, is frozen at its last finite state and flagged ``diverged``, like in MJX.
- Body variants: one ``MjModel`` per set (``mujoco.rollout`` takes a list).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import jax
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from quadgait import devices
from quadgait._choices import LEGS
from quadgait.body import Body, variant_model
from quadgait.engines.common import (
    CONTACT_FORCE_MIN,
    DIVERGED_SPEED,
    EngineResult,
    Recording,
    fallen,
    finite_sets,
    record_sample,
    solver_options,
    trunk_box,
)
from quadgait.errors import BodyError, ConfigError
from quadgait.model import cpg
from quadgait.model.controller import Sensors, make_controller, per_set
from quadgait.model.params import Params
from quadgait.model.profile import Profile, values_over

__all__ = ["engine_model", "run", "FOOT_SITE_SCALE", "SENSORS"]

FOOT_SITE_SCALE = 1.5  # touch site radius / foot radius: holds the contact point of any penetration < 1 radius
SENSORS = ("touch LF, LH, RF, RH (N)", "touch trunk (N)", "actuatorfrc LF, LH, RF, RH knee (N)")
_PREFIX = "quadgait_engine_"


@functools.lru_cache(maxsize=8)
def engine_model(body: Body) -> mujoco.MjModel:
    """The body's MuJoCo model with the engine's sensors (:data:`SENSORS`) and auto-reset off.

    Built from the body's MJCF text with ``MjSpec``; sites and sensors do not move any
    body, joint, geom, actuator or pair id, which is checked.
    """
    if not body.xml:
        raise BodyError("the MuJoCo C engine needs the body's MJCF text: load it with quadgait.body.load")
    spec = mujoco.MjSpec.from_string(body.xml)
    m0 = body.mj_model
    for leg, g in zip(LEGS, body.foot_geoms):
        geom = spec.geom(mujoco.mj_id2name(m0, mujoco.mjtObj.mjOBJ_GEOM, int(g)))
        parent = spec.body(mujoco.mj_id2name(m0, mujoco.mjtObj.mjOBJ_BODY, int(m0.geom_bodyid[g])))
        if m0.geom_type[g] != mujoco.mjtGeom.mjGEOM_SPHERE:
            raise BodyError(f"the MuJoCo C engine reads foot loads from spheres; {leg}_foot is not one")
        parent.add_site(name=f"{_PREFIX}{leg}_foot", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                        pos=geom.pos, size=[FOOT_SITE_SCALE * m0.geom_size[g][0], 0, 0])
        spec.add_sensor(name=f"{_PREFIX}{leg}_load", type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{_PREFIX}{leg}_foot")
    tg = body.trunk_geom
    trunk = spec.geom(mujoco.mj_id2name(m0, mujoco.mjtObj.mjOBJ_GEOM, tg))
    spec.body(mujoco.mj_id2name(m0, mujoco.mjtObj.mjOBJ_BODY, body.trunk_body)).add_site(
        name=f"{_PREFIX}trunk", type=mujoco.mjtGeom(int(m0.geom_type[tg])), pos=trunk.pos, quat=trunk.quat,
        size=1.05 * np.asarray(m0.geom_size[tg]))
    spec.add_sensor(name=f"{_PREFIX}trunk_load", type=mujoco.mjtSensor.mjSENS_TOUCH,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{_PREFIX}trunk")
    for leg, a in zip(LEGS, body.knee_actuator):
        spec.add_sensor(name=f"{_PREFIX}{leg}_knee_force", type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                        objtype=mujoco.mjtObj.mjOBJ_ACTUATOR,
                        objname=mujoco.mj_id2name(m0, mujoco.mjtObj.mjOBJ_ACTUATOR, int(a)))
    m = spec.compile()
    for field in ("nq", "nv", "nu", "nbody", "ngeom", "njnt", "npair"):
        if getattr(m, field) != getattr(m0, field):
            raise BodyError(f"the engine's sensor model changed {field}: {getattr(m0, field)} -> {getattr(m, field)}")
    if m.nsensordata != m0.nsensordata + 9:
        raise BodyError("the engine's sensors did not compile as expected")
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    return m


# Steps whose profile values are evaluated at once (quadgait.model.profile.values_over): a few MB per block.
PROFILE_BLOCK = 256


def sensor_columns(body: Body) -> tuple[np.ndarray, int, np.ndarray]:
    """Columns of sensordata: feet [4], trunk, knee forces [4] (the engine's sensors follow the model's own)."""
    first = body.mj_model.nsensordata
    return first + np.arange(4), first + 4, first + 5 + np.arange(4)


def _models(body: Body, config: Any, body_values: dict[str, np.ndarray], size: int) -> list[mujoco.MjModel]:
    """One model per set: the engine model, or a variant of it per distinct body, with the config's solver settings."""
    base = engine_model(body)
    names = sorted(body_values)
    built: dict[tuple, mujoco.MjModel] = {}
    out = []
    for i in range(size):
        key = tuple(float(body_values[n][i]) for n in names)
        if key not in built:
            m = variant_model(body, dict(zip(names, key)), model=base)  # a copy (the body itself: no values)
            _configure(m, config)
            _check_warmstart_recovery(m, config)
            built[key] = m
        out.append(built[key])
    return out


def _check_warmstart_recovery(m: mujoco.MjModel, config: Any) -> None:
    """The per-set warmstart is recovered as (qvel' - qvel) / h: exact only for Euler without implicit damping."""
    if not config.warmstart:
        return
    implicit = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP) and np.any(m.dof_damping > 0)
    if m.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER or implicit:
        raise ConfigError(
            "the MuJoCo C engine recovers each set's solver warmstart from an explicit Euler step; this model "
            "integrates otherwise (another integrator, or joint damping with eulerdamp on): use warmstart=False"
        )


def _configure(m: mujoco.MjModel, config: Any) -> None:
    """SimConfig's solver settings and time step (:func:`quadgait.engines.common.solver_options`, as for MJX); auto-reset off."""
    for name, value in solver_options(config).items():
        setattr(m.opt, name, value)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET


def _start_states(models: list[mujoco.MjModel], home: np.ndarray) -> np.ndarray:
    """[B, nstate] full physics states at the start postures, at rest."""
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(models[0], spec)
    out = np.zeros((len(models), nstate))
    d = mujoco.MjData(models[0])
    for i, m in enumerate(models):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = home[i]
        mujoco.mj_getState(m, d, out[i], spec)
    return out


def initial_cpg(seeds: np.ndarray, start: str) -> cpg.CPGState:
    """The same start states as the MJX engine (jax.random from each seed), as float64 [B, 4]."""
    with jax.default_device(jax.devices("cpu")[0]):
        states = jax.vmap(lambda s: cpg.initial_state(jax.random.key(s), start))(np.asarray(seeds, np.uint32))
    return cpg.CPGState(*(np.asarray(x, np.float64) for x in states))


def _cores() -> int:
    return max(1, devices.usable_cores())


def run(body: Body, config: Any, params: Params, seeds: np.ndarray, body_values: dict[str, np.ndarray],
        home: np.ndarray, threads: int | None = None,
        profile: Profile | None = None) -> EngineResult:
    """Roll out B sets; returns an :class:`~quadgait.engines.common.EngineResult` (Recording [B, S, ...],
    fell_step, diverged_step, work, mass) like the MJX engine.

    ``params`` fields are [B]; ``seeds`` [B]; ``body_values`` name -> [B] (empty: the body
    itself); ``home`` [B, nq] start postures. Steps are int (-1: did not happen).
    ``profile`` (:class:`quadgait.model.profile.Profile`, [B, K]): parameters that vary over time,
    evaluated before every control update; None: constant parameters, the loop unchanged.

    The batch is split into one contiguous part per thread (``threads``, default the
    usable cores); each thread runs its part's whole closed loop, stepping the physics
    with ``mujoco.rollout`` on that thread (GIL released) while the other threads' NumPy
    controller work proceeds: the controller's time overlaps the physics. Sets never
    interact, so the numbers do not depend on the split.
    """
    size = int(seeds.shape[0])
    models = _models(body, config, body_values, size)
    state = _start_states(models, np.asarray(home, np.float64))
    c0 = initial_cpg(seeds, config.start)
    fields = per_set(params)
    n = max(1, min(threads or _cores(), size))
    bounds = np.linspace(0, size, n + 1).astype(int)
    parts = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]

    def one(part: slice):
        sub = type(fields)(**{f: getattr(fields, f)[part] for f in vars(fields)})
        own = None if profile is None else Profile(profile.times[part], {k: v[part] for k, v in profile.values.items()})
        return _run_part(body, config, sub, cpg.CPGState(*(x[part] for x in c0)), models[part], state[part], own)

    if n == 1:
        results = [one(parts[0])]
    else:
        with ThreadPoolExecutor(max_workers=n, thread_name_prefix="quadgait-mujoco") as pool:
            results = list(pool.map(one, parts))
    recording = Recording(*(np.concatenate([r[0][k] for r in results]) for k in range(len(Recording._fields))))
    fell, div, work = (np.concatenate([r[i] for r in results]) for i in (1, 2, 3))
    mass = np.asarray([float(np.sum(m.body_mass)) for m in models])
    return EngineResult(recording, fell, div, work, mass)


def _run_part(body: Body, config: Any, params: Params, c: cpg.CPGState, models: list[mujoco.MjModel],
              state: np.ndarray, profile: Profile | None = None) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
    """The closed loop of one part of the batch on the calling thread (see :func:`run`)."""
    size = len(models)
    m0 = models[0]
    dt = float(m0.opt.timestep)
    pre, every, samples = config.steps(body)
    total = pre + every * samples
    nq, nv, nu = m0.nq, m0.nv, m0.nu
    qpos_at = mujoco.mj_stateSize(m0, mujoco.mjtState.mjSTATE_TIME)
    qvel_at = qpos_at + nq
    foot_cols, trunk_col, knee_cols = sensor_columns(body)

    state = np.ascontiguousarray(state)
    nxt = np.empty_like(state)
    sensordata = np.zeros((size, m0.nsensordata))
    ctrl = np.zeros((size, 1, nu))
    warm = np.zeros((size, nv))
    options = dict(start=config.start, integrator=config.cpg_integrator, substeps=config.cpg_substeps,
                   swing_rule=config.swing_rule)
    controller = make_controller(params, **options)
    step_params = params  # a profile's values replace them at every step
    load = np.zeros((size, 4))  # the first update reads zero loads, as in the MJX engine
    feet = np.zeros((size, 4))
    fell_step = np.full(size, -1, np.int64)
    div_step = np.full(size, -1, np.int64)
    work_legs = np.zeros((size, 4))
    all_finite = np.ones(size, bool)
    cos_tilt = math.cos(config.fall_tilt)
    box = trunk_box(body)
    # Samples first while recording (each sample a contiguous write), sets first at the end.
    rec = {k: np.zeros((samples, size) + shape, dtype) for k, (shape, dtype) in _record_layout(nq, config).items()}
    hip_q, knee_q = _index(qpos_at + body.hip_qpos), _index(qpos_at + body.knee_qpos)
    hip_v, knee_v = _index(qvel_at + body.hip_dof), _index(qvel_at + body.knee_dof)
    hip_a, knee_a = _index(body.hip_actuator), _index(body.knee_actuator)
    qvel = slice(qvel_at, qvel_at + nv)
    datas = [mujoco.MjData(m0)]
    control_spec = mujoco.mjtState.mjSTATE_CTRL.value

    # This thread steps its part (nthread=0: on the calling thread, the GIL released); the parts
    # run in parallel threads, one per core (faster than one pool stepping the whole batch:
    # docs/performance.md, "Design choices").
    pool = mj_rollout.Rollout(nthread=0)
    with contextlib.closing(pool):
        for n in range(1, total + 1):
            dtheta, dlength = state[:, hip_v], state[:, knee_v]
            sensors = Sensors(state[:, hip_q], dtheta, state[:, knee_q], dlength, load)
            if profile is not None:  # the parameters at this update's time (quadgait.model.profile)
                j = (n - 1) % PROFILE_BLOCK
                if j == 0:  # the next block of steps' values at once, [T, B, 4] per parameter
                    ts = np.arange(n - 1, min(n - 1 + PROFILE_BLOCK, total)) * dt
                    block = {k: np.repeat(v[:, :, None], 4, axis=2) for k, v in values_over(profile, ts).items()}
                step_params = dataclasses.replace(params, **{k: v[j] for k, v in block.items()})
            c_new, command = controller.apply(c, sensors, dt, step_params)  # Eqs. (1)-(10), feed2
            tau, force = command.hip_torque, command.knee_force
            ctrl[:, 0, hip_a] = tau
            ctrl[:, 0, knee_a] = force
            pool.rollout(models, datas, state, ctrl, nstep=1, skip_checks=True, control_spec=control_spec,
                         initial_warmstart=warm if config.warmstart else None, state=nxt, sensordata=sensordata)
            feet_new = sensordata[:, foot_cols]
            load_new = np.maximum(sensordata[:, knee_cols], 0.0) if config.load_signal == "knee_axial" else feet_new
            # The fault rule (finite state, CPG and loads, no joint past DIVERGED_SPEED): first for the
            # whole part at once (a sum of finite numbers of these sizes is finite, NaN and inf
            # propagate into it; a NaN speed fails the bound), set by set only when that fails.
            checksum = float(nxt.sum()) + float(load_new.sum()) + sum(float(x.sum()) for x in c_new)
            speeds = nxt[:, qvel]
            if math.isfinite(checksum) and max(-float(speeds.min()), float(speeds.max())) < DIVERGED_SPEED:
                finite = all_finite
            else:
                finite = finite_sets((nxt, load_new, *c_new), speeds, np)
            # Faults stay local: a non-finite set keeps its last finite state (and is flagged).
            bad = ~finite
            any_bad = bad.any()
            if any_bad:
                nxt[bad] = state[bad]
                c_new = cpg.CPGState(*(np.where(bad[:, None], old, new) for new, old in zip(c_new, c)))
                feet_new = np.where(bad[:, None], feet, feet_new)
                load_new = np.where(bad[:, None], load, load_new)
                div_step[bad & (div_step < 0)] = n
            if config.warmstart:
                new_warm = (nxt[:, qvel] - state[:, qvel]) / dt  # = this step's qacc (Euler): the next warmstart
                warm = np.where(bad[:, None], warm, new_warm) if any_bad else new_warm
            j = (n - pre - 1) // every  # the sample this step belongs to (< 0 before the window)
            if j >= 1:  # work from the first sample on: the interval of the distance
                power = np.abs(tau * dtheta)
                power += np.abs(force * dlength)
                if any_bad:
                    power[bad] = 0.0
                work_legs += power  # W per leg; x dt and summed over the legs at the end
            state, nxt = nxt, state
            c, feet, load = c_new, feet_new.copy(), load_new.copy()
            qpos = state[:, qpos_at:qpos_at + nq]
            on_floor = sensordata[:, trunk_col] > CONTACT_FORCE_MIN
            if any_bad:
                on_floor &= finite
            down = fallen(qpos[:, 2], qpos[:, 3:7], on_floor, box, config.fall_height, cos_tilt)  # the fall rule
            fell_step[down & (fell_step < 0)] = n
            if n > pre and (n - pre) % every == 0:
                k = (n - pre) // every - 1
                for name, value in record_sample(feet, c, load, qpos, state[:, hip_q], config, np).items():
                    rec[name][k] = value  # the record rule
    recording = Recording(**{k: np.ascontiguousarray(np.swapaxes(v, 0, 1)) for k, v in rec.items()})
    return recording, fell_step, div_step, work_legs.sum(axis=1) * dt


def _index(index: np.ndarray) -> slice | np.ndarray:
    """A static index as a slice when it steps evenly (a view, no copy), else as it is."""
    index = np.asarray(index)
    steps = np.diff(index)
    if len(index) > 1 and np.all(steps == steps[0]) and steps[0] > 0:
        return slice(int(index[0]), int(index[-1]) + 1, int(steps[0]))
    return index


def _record_layout(nq: int, config: Any) -> dict[str, tuple[tuple[int, ...], Any]]:
    """Per-sample shape and dtype of each Recording field (as the MJX engine records them)."""
    return {
        "contact": ((4,), bool),
        "swing": ((4,), bool),
        "load": ((4,), np.float32),
        "trunk_pos": ((3,), np.float32),
        "trunk_quat": ((4,), np.float32),
        "hip_angle": ((4,), np.float32),
        "qpos": ((nq if config.record_qpos else 0,), np.float32),
    }


