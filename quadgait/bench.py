"""Throughput benchmark: both engines' closed loops against their baselines, side by side in one run.

:func:`run_benchmark` times, on one machine and one model (the bundled body unless given),
the fused MJX rollout and the MuJoCo C engine's closed loop against MJX physics alone (zero
control, a replayed walk, the replayed walk with no convergence stop), a Python loop
(:class:`NumpyController`) and ``mujoco.rollout`` open loop; the first call's time in new
processes with an empty and a warm persistent cache; memory per set; and the ratios against
the project's goals (:data:`GOALS`). What each figure of the result means, the goals and the
numbers measured so far: docs/performance.md.

The CLI: ``quadgait bench [--quick] [--json] [--engine E]``; ``python -m quadgait.bench
[--quick] [--json]`` does the same (and runs the benchmark's subprocesses, ``--child``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_BATCHES",
    "DEFAULT_STEPS",
    "GOALS",
    "REFERENCE_BATCH",
    "NumpyController",
    "bench_config",
    "format_report",
    "run_benchmark",
]

DEFAULT_BATCHES = (1, 256, 1024, 4096)
DEFAULT_STEPS = 200  # physics steps per rollout (0.2 s at dt 1 ms)
REFERENCE_BATCH = 1024  # the batch the headline ratios are taken at
MEMORY_BATCHES = (256, 1024)
ROLLOUT_BATCHES = (256, 1024)
PYTHON_LOOP_STEPS = 6000  # timed in 6 pieces of 1000 steps; the fastest counts (a shared machine)
COMPILE_BATCH = 16  # small: the first call is then nearly all tracing + compile
QUICK = {
    "batches": (4,),
    "steps": 20,
    "memory_batches": (4, 32),
    "rollout_batches": (8,),
    "python_loop_steps": 150,
    "compile_batch": 4,
}
# The project's goals for the ratios (see docs/performance.md, where each goal is stated and tracked):
# ratio -> (comparison, limit, note, the engine the goal is about; None: the best of those timed).
GOAL_LIMITS = {
    "best_engine_over_rollout_replay": (">=", 0.9, "", None),
    "fused_over_rollout_replay": (">=", 0.5, " (stretch)", "mjx"),
    "controller_overhead": ("<", 0.05, " at every batch", "mjx"),
    "fused_over_python_loop": (">=", 4.0, "", "mjx"),
    "mujoco_over_python_loop": (">=", 4.0, "", "mujoco"),
    "compile_cached_s": ("<", 3.0, "", "mjx"),
}
GOALS = {name: f"{op} {limit}{note}" for name, (op, limit, note, _) in GOAL_LIMITS.items()}
ENGINES = ("mjx", "mujoco")
REPLAY_ROUNDS = 4  # open-loop replay and the MuJoCo closed loop timed in alternation, best of each
K2_SPREAD = (0.07, 0.09)  # k2 (Table 1: 0.08) drawn uniformly, so that the sets differ
CHILD_TIMEOUT_S = 300


def _log(message: str, start: float | None = None) -> None:
    stamp = f"[{time.perf_counter() - start:6.1f} s] " if start is not None else ""
    print(f"bench: {stamp}{message}", file=sys.stderr, flush=True)


# --- the Python-loop baseline: mj_step and the one controller, one env ---------------

class NumpyController:
    """One env's closed loop in MuJoCo C the plain way: :mod:`quadgait.model.controller` in NumPy between ``mj_step`` calls.

    A thin use of the project's one controller (no copy of the equations): ``step(data)``
    reads the hip angles, linear-joint lengths and loads (the MuJoCo C engine's touch
    sensors, :func:`quadgait.engines.mujoco_c.engine_model`; ``data`` must be of that model,
    :attr:`model`), applies the controller and writes ``data.ctrl``; then call
    ``mujoco.mj_step(controller.model, data)``. float64, the same random CPG start as the
    engines for ``seed``.
    """

    def __init__(self, body: Any, params: Any, seed: int = 0, dt: float | None = None) -> None:
        from quadgait.engines import mujoco_c as mujoco_engine
        from quadgait.model.controller import make_controller, per_set
        from quadgait.model.params import broadcast

        self.body = body
        self.model = mujoco_engine.engine_model(body)
        self.dt = float(dt if dt is not None else body.timestep)
        self.controller = make_controller(per_set(broadcast(params, 1)))
        self.state = mujoco_engine._initial_cpg(np.asarray([seed]), "random")
        self.feet = mujoco_engine._sensor_columns(body)[0]
        self.load = np.zeros((1, 4))

    def step(self, data: Any) -> None:
        from quadgait.model.controller import Sensors

        b = self.body
        sensors = Sensors(data.qpos[b.hip_qpos][None], data.qvel[b.hip_dof][None], data.qpos[b.knee_qpos][None],
                          data.qvel[b.knee_dof][None], data.sensordata[self.feet][None])
        self.state, command = self.controller.apply(self.state, sensors, self.dt)
        data.ctrl[b.hip_actuator] = command.hip_torque[0]
        data.ctrl[b.knee_actuator] = command.knee_force[0]


def python_loop(body: Any, params: Any, steps: int, seed: int = 0, chunks: int = 3) -> dict[str, float]:
    """Steps/s of ``mj_step`` + :class:`NumpyController` in a Python loop, and of ``mj_step`` alone.

    One walk of ``steps`` steps from the home pose, timed in ``chunks`` pieces; the rate
    is that of the fastest piece (the machine may be shared).
    """
    import mujoco

    from quadgait.engines.mujoco_c import engine_model

    m = engine_model(body)  # the body with the C engine's load sensors
    piece = max(1, steps // chunks)

    def fresh() -> Any:
        d = mujoco.MjData(m)
        d.qpos[:] = body.home_qpos
        mujoco.mj_forward(m, d)
        return d

    d = fresh()
    controller = NumpyController(body, params, seed)
    controller.step(d)  # warm the code paths
    mujoco.mj_step(m, d)
    d = fresh()
    controller = NumpyController(body, params, seed)
    closed = math.inf
    for _ in range(chunks):
        start = time.perf_counter()
        for _ in range(piece):
            controller.step(d)
            mujoco.mj_step(m, d)
        closed = min(closed, time.perf_counter() - start)
    walked = piece * chunks
    advance, height = float(d.qpos[0] - body.home_qpos[0]), float(d.qpos[2])
    d = fresh()
    bare = math.inf
    for _ in range(chunks):
        start = time.perf_counter()
        for _ in range(piece):
            mujoco.mj_step(m, d)
        bare = min(bare, time.perf_counter() - start)
    return {
        "steps_per_s": piece / closed,
        "mj_step_only_steps_per_s": piece / bare,
        "steps": walked,
        # the closed loop's own gait, a check that the baseline walks (Table 1: about 1.1 m/s)
        "speed_m_s": advance / (walked * m.opt.timestep),
        "trunk_height_end_m": height,
    }


# --- the batched measurements ------------------------------------------------------

def bench_config(steps: int = DEFAULT_STEPS, dt: float = 0.001) -> Any:
    """The short rollout timed here: ``steps`` physics steps, the final half recorded at 2 ms."""
    from quadgait.engines.simulate import SimConfig

    duration = steps * dt
    interval = 0.002 if steps >= 4 else dt
    window = max(interval, round(duration / 2 / interval) * interval)
    return SimConfig(duration=duration, record_window=min(window, duration), record_interval=interval)


def _bench_params(batch: int) -> Any:
    from quadgait.model import params as P

    rng = np.random.default_rng(0)
    k2 = rng.uniform(*K2_SPREAD, batch)
    return P.with_overrides(P.broadcast(P.TABLE1, batch), {"k2": k2}).validate()


def _best_time(call: Callable[[], Any], min_total: float = 1.0, max_calls: int = 5) -> tuple[float, int]:
    """The shortest of repeated timed calls (repeated while under ``min_total`` s in all)."""
    best, total, calls = math.inf, 0.0, 0
    while calls < max_calls and (calls == 0 or total < min_total):
        t0 = time.perf_counter()
        call()
        dt = time.perf_counter() - t0
        best, total, calls = min(best, dt), total + dt, calls + 1
    return best, calls


class _ClosedLoop:
    """The closed loop of one engine at one batch size, via ``simulate``: warmed by a first call, then timed.

    The engine is ``config.engine``: the fused MJX rollout (``"mjx"``) or the MuJoCo C
    engine (``"mujoco"``, :mod:`quadgait.engines.mujoco_c`).
    """

    def __init__(self, body: Any, config: Any, batch: int) -> None:
        self.body, self.config, self.batch = body, config, batch
        self.params = _bench_params(batch)
        self.seeds = np.arange(batch)
        self.warmed = False

    def _call(self) -> Any:
        from quadgait.engines.simulate import simulate

        return simulate(self.params, seeds=self.seeds, body=self.body, config=self.config)

    def compile(self) -> float:
        """The first call: trace (or load a saved program), compile (or load), one run."""
        t0 = time.perf_counter()
        self._call()
        self.warmed = True
        return time.perf_counter() - t0

    def measure(self) -> dict[str, Any]:
        if not self.warmed:
            self._call()
            self.warmed = True
        last: dict[str, Any] = {}
        best, calls = _best_time(lambda: last.update(r=self._call()))
        r = last["r"]
        return {
            "steps_per_s": r.env_steps / best,
            "run_s": best,
            "calls": calls,
            "env_steps": r.env_steps,
            "fell": int(np.sum(r.fell)),
            "diverged": int(np.sum(r.diverged)),
        }


def replay_controls(body: Any, params: Any, steps: int, seed: int = 0) -> np.ndarray:
    """The controls [steps, nu] that :class:`NumpyController` applies in MuJoCo C, from the home pose.

    Replayed open loop in MJX, they make physics alone do the work of a walk (changing
    contacts, active solver) without any controller in the graph.
    """
    import mujoco

    controller = NumpyController(body, params, seed)
    m = controller.model
    d = mujoco.MjData(m)
    d.qpos[:] = body.home_qpos
    mujoco.mj_forward(m, d)
    out = np.empty((steps, m.nu))
    for i in range(steps):
        controller.step(d)
        out[i] = d.ctrl
        mujoco.mj_step(m, d)
    return out


class _Physics:
    """MJX physics alone: ``jit(vmap(fori_loop(mjx.step)))`` over B home poses, open-loop controls.

    One compiled function, timed with zero control (``zero``) and with the controls of
    :func:`replay_controls` (``replay``); ``ctrl`` is read from a [B, steps, nu] input.
    """

    def __init__(self, body: Any, config: Any, batch: int, steps: int, replay: np.ndarray | None = None) -> None:
        import jax
        import jax.numpy as jnp

        from quadgait.body import mjx
        from quadgait.engines import common as sim

        m = sim._configured_model(body, config, body.mjx_model)  # the fused rollout's solver settings
        self.model, self.batch, self.steps = m, batch, steps

        def run(d: Any, u: Any) -> Any:
            return jax.lax.fori_loop(0, steps, lambda i, x: mjx.step(m, x.replace(ctrl=u[i])), d)

        self.single, self.parallel = jax.jit(jax.vmap(run)), jax.pmap(jax.vmap(run))
        d0 = mjx.make_data(m).replace(qpos=jnp.asarray(body.home_qpos, jnp.float32))
        self.data = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), d0)
        shape = (batch, steps, m.nu)
        self.controls = {"zero": jnp.zeros(shape, d0.ctrl.dtype)}
        if replay is not None:
            self.controls["replay"] = jnp.asarray(np.broadcast_to(replay[:steps], shape), d0.ctrl.dtype)
        self.ready = False

    def _call(self, u: Any) -> Any:
        from quadgait import devices

        return devices.map_batch(self.single, self.parallel, (self.data, u), self.batch)

    def compile(self) -> float:
        """The first call, as for the fused rollout: compile (or load), one run."""
        t0 = time.perf_counter()
        self._call(self.controls["zero"])
        self.ready = True
        return time.perf_counter() - t0

    def measure(self, name: str = "zero") -> dict[str, Any]:
        if not self.ready:
            self.compile()
        u = self.controls[name]
        last: dict[str, Any] = {}
        best, calls = _best_time(lambda: last.update(d=self._call(u)))
        qpos = np.asarray(last["d"].qpos)
        return {
            "steps_per_s": self.batch * self.steps / best,
            "run_s": best,
            "calls": calls,
            "finite": bool(np.all(np.isfinite(qpos))),
            "trunk_height_end_m": float(np.mean(qpos[:, 2])),
        }


def _rollout(body: Any, batch: int, steps: int, nthread: int, replay: np.ndarray | None = None) -> dict[str, Any]:
    """``mujoco.rollout`` open loop from B copies of the home pose on ``nthread`` threads.

    Timed with zero control, and with :func:`replay_controls` (``replay_steps_per_s``) when given.
    """
    import mujoco
    from mujoco import rollout as mj_rollout

    m = body.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = body.home_qpos
    mujoco.mj_forward(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    initial = np.tile(state0, (batch, 1))
    controls = {"zero": np.zeros((batch, steps, m.nu))}
    if replay is not None:
        controls["replay"] = np.ascontiguousarray(np.broadcast_to(replay[:steps], (batch, steps, m.nu)))
    out = np.empty((batch, steps, state0.shape[0]))
    sensors = np.empty((batch, steps, m.nsensordata))
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    pool = mj_rollout.Rollout(nthread=nthread)
    result: dict[str, Any] = {"nthread": nthread}
    try:
        for name, control in controls.items():
            def call() -> None:
                pool.rollout(m, datas, initial, control, state=out, sensordata=sensors)

            call()  # warm the pool
            best, calls = _best_time(call)
            prefix = "" if name == "zero" else f"{name}_"
            result.update({f"{prefix}steps_per_s": batch * steps / best, f"{prefix}run_s": best, f"{prefix}calls": calls})
    finally:
        pool.close()
    return result


# --- subprocesses: compile time with a cold / warm persistent cache, peak memory ------

def _child(spec: dict[str, Any]) -> dict[str, Any]:
    """Run in a new process: the fused rollout at one shape.

    ``mode`` "compile": the wall time of the first ``simulate`` call (tracing, compile or
    cache load, run), and of a second one when ``second``. ``mode`` "memory": a first
    (compiling) call, then give freed memory back (``malloc_trim``), reset the peak-RSS mark, run
    once, and report the peak RSS growth of the run.
    """
    from quadgait.cache import enable_compilation_cache

    enable_compilation_cache(spec["cache"])  # "off" leaves it off
    from quadgait.body import default_body
    from quadgait.engines import common as sim  # noqa: F401  (imported before the timed calls)

    job = _ClosedLoop(default_body(), bench_config(spec["steps"]), spec["batch"])
    out: dict[str, Any] = {"batch": spec["batch"], "mode": spec["mode"]}
    if spec["mode"] == "memory":
        out["compile_s"] = job.compile()
        out["rss_after_compile_kb"] = _status_kb("VmRSS")
        out["trimmed"] = _malloc_trim()
        out["hwm_reset"] = _reset_hwm()
        out["rss_before_kb"] = _status_kb("VmRSS")
        r = job._call()
        out["hwm_kb"] = _status_kb("VmHWM")
        out["growth_bytes"] = (out["hwm_kb"] - out["rss_before_kb"]) * 1024
        out["env_steps"] = r.env_steps
        return out
    t0 = time.perf_counter()
    r = job._call()
    out["first_call_s"] = time.perf_counter() - t0
    out["env_steps"] = r.env_steps
    if spec.get("second"):
        t0 = time.perf_counter()
        job._call()
        out["second_call_s"] = time.perf_counter() - t0
    out["hwm_kb"] = _status_kb("VmHWM")
    return out


def _malloc_trim() -> bool:
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        return False
    return True


def _reset_hwm() -> bool:
    """Reset the kernel's peak-RSS mark (VmHWM) to the present RSS (Linux >= 4.0)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _status_kb(field: str) -> int:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    # Not Linux: ru_maxrss (kB on Linux, bytes on macOS) is the best there is.
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return (peak // 1024 if sys.platform == "darwin" else peak) if field == "VmHWM" else 0


def _spawn(spec: dict[str, Any]) -> subprocess.Popen:
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return subprocess.Popen(
        [sys.executable, "-m", "quadgait.bench", "--child", json.dumps(spec)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _collect(proc: subprocess.Popen, what: str) -> dict[str, Any]:
    try:
        stdout, stderr = proc.communicate(timeout=CHILD_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise RuntimeError(f"benchmark subprocess ({what}) ran past {CHILD_TIMEOUT_S} s") from None
    lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = (stderr or stdout).strip().splitlines()[-5:]
        raise RuntimeError(f"benchmark subprocess ({what}) failed (exit {proc.returncode}): " + " | ".join(tail))
    return json.loads(lines[-1])


def _current_cache_dir() -> str:
    """The main process's persistent cache dir ("off" when none), enabling quadgait's default."""
    import jax

    from quadgait.cache import enable_compilation_cache

    current = jax.config.jax_compilation_cache_dir
    if not current:
        enabled = enable_compilation_cache()
        current = str(enabled) if enabled is not None else None
    return str(current) if current else "off"


# --- the benchmark ----------------------------------------------------------------

def _machine() -> dict[str, Any]:
    import jax
    import mujoco

    from quadgait import devices

    return {
        "cpu_count": os.cpu_count(),
        "cpu_affinity": devices.usable_cores(),
        "processor": platform.processor() or platform.machine(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": _version("jaxlib"),
        "mujoco": mujoco.__version__,
        "mujoco_mjx": _version("mujoco-mjx"),
        "device": str(jax.devices()[0]),
        "devices": devices.count(),  # the batch is split over these (quadgait.devices)
        "device_batch_max": devices.DEVICE_BATCH_MAX,
        "backend": jax.default_backend(),
        "loadavg_start": list(os.getloadavg()),
    }


def _version(distribution: str) -> str | None:
    """An installed distribution's version, None when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(distribution)
    except PackageNotFoundError:
        return None


def _at(mapping: dict[int, float], batch: int) -> tuple[int, float]:
    """(batch, value) at ``batch``, else at the largest batch present."""
    if batch in mapping:
        return batch, mapping[batch]
    key = max(mapping)
    return key, mapping[key]


def _meets_goals(ratios: dict[str, Any], engines: Sequence[str]) -> dict[str, bool | None]:
    """Each goal of :data:`GOAL_LIMITS` met (at every batch for a ratio by batch); None where its engine was not run."""
    meets: dict[str, bool | None] = {}
    for name, (op, limit, _, engine) in GOAL_LIMITS.items():
        values = ratios[name].values() if isinstance(ratios[name], dict) else [ratios[name]]
        met = all(v >= limit if op == ">=" else v < limit for v in values)
        meets[name] = None if engine is not None and engine not in engines else met
    return meets


def run_benchmark(
    batches: Sequence[int] = DEFAULT_BATCHES,
    steps: int | None = None,
    quick: bool = False,
    *,
    body: Any = None,
    progress: bool = True,
    engines: Sequence[str] = ENGINES,
) -> dict[str, Any]:
    """Measure the fused rollout and its baselines in one run; a JSON-ready dict (its figures: docs/performance.md).

    Phases: (a-b) per batch, warm the fused rollout and physics alone (a first call, which
    compiles), then time one and the other; (c) the Python loop and ``mujoco.rollout``; (d) compile
    time in new processes (empty, then warm persistent cache); (e) memory in two new
    processes (which overlap each other: they time nothing).

    ``quick=True``: tiny batches and steps, for tests: the numbers mean nothing;
    ``compile_s`` is then this process's first call of the first shape (a cache load
    when the persistent cache holds it) and the subprocesses overlap.
    ``steps`` defaults to :data:`DEFAULT_STEPS` (20 when quick). Progress goes to stderr
    unless ``progress=False``. ``engines``: the closed loops to time, ``"mjx"`` (the fused
    rollout, with physics alone, compile and memory) and/or ``"mujoco"`` (the MuJoCo C
    engine, ``mujoco_closed_loop_steps_per_s``); the baselines run either way.
    """
    from quadgait.body import default_body
    from quadgait.engines.simulate import RECORD_BYTES_PER_SAMPLE, SimConfig
    from quadgait.model.params import TABLE1

    start = time.perf_counter()
    log = (lambda msg: _log(msg, start)) if progress else (lambda msg: None)
    if quick:
        batches = QUICK["batches"] if tuple(batches) == DEFAULT_BATCHES else tuple(batches)
        steps = steps or QUICK["steps"]
        memory_batches, rollout_batches = QUICK["memory_batches"], QUICK["rollout_batches"]
        loop_steps, compile_batch = QUICK["python_loop_steps"], QUICK["compile_batch"]
    else:
        steps = steps or DEFAULT_STEPS
        memory_batches, rollout_batches = MEMORY_BATCHES, ROLLOUT_BATCHES
        loop_steps, compile_batch = PYTHON_LOOP_STEPS, COMPILE_BATCH
    batches = tuple(sorted({int(b) for b in batches}))
    if not batches or batches[0] < 1 or steps < 2:
        raise ValueError("batches must be positive integers and steps >= 2")
    engines = tuple(engines)
    if not engines or any(e not in ENGINES for e in engines):
        raise ValueError(f"engines must be some of {', '.join(ENGINES)}, got {engines!r}")
    want_mjx, want_c = "mjx" in engines, "mujoco" in engines

    body = body if body is not None else default_body()
    config = bench_config(steps)
    pre, every, samples = config.steps(body)
    total_steps = pre + every * samples
    nthread = os.cpu_count() or 1
    machine = _machine()
    cache = _current_cache_dir()
    timings: dict[str, float] = {}
    log(f"batches {list(batches)}, {total_steps} steps, {nthread} threads, persistent cache {cache}")

    tmp = tempfile.TemporaryDirectory(prefix="quadgait-bench-")
    cold_cache = os.path.join(tmp.name, "jax")
    memory_cache = cache if cache != "off" else os.path.join(tmp.name, "jax-memory")
    memory_specs = {b: {"batch": b, "steps": steps, "cache": memory_cache, "mode": "memory"} for b in memory_batches}
    running: dict[Any, subprocess.Popen] = {}
    try:
        if quick and want_mjx:  # overlap the memory processes with everything else
            running = {b: _spawn(spec) for b, spec in memory_specs.items()}

        # (a-b) per batch: warm both with a first call (the persistent cache may serve
        # them), then time the fused rollout and physics alone side by side.
        fused, physics, replay, full_solver = {}, {}, {}, {}
        controls = replay_controls(body, TABLE1, total_steps)
        full_config = dataclasses.replace(config, solver_tolerance=0.0)  # no step stops on convergence
        for b in batches if want_mjx else ():
            t0 = time.perf_counter()
            fused_job, physics_job = _ClosedLoop(body, config, b), _Physics(body, config, b, total_steps, controls)
            full_job = _Physics(body, full_config, b, total_steps, controls)
            fused_compile, physics_compile = fused_job.compile(), physics_job.compile()
            full_job.compile()
            log(f"compiled B={b}: fused {fused_compile:.1f} s, physics {physics_compile:.1f} s")
            timings[f"compile_batch_{b}"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            fused[b] = {**fused_job.measure(), "compile_s": fused_compile}
            physics[b] = {**physics_job.measure("zero"), "compile_s": physics_compile}
            replay[b] = physics_job.measure("replay")
            full_solver[b] = full_job.measure("replay")
            log(f"B={b:5d}: fused {fused[b]['steps_per_s']:8.0f}, physics {physics[b]['steps_per_s']:8.0f} "
                f"(replayed walk {replay[b]['steps_per_s']:8.0f}, all solver iterations "
                f"{full_solver[b]['steps_per_s']:8.0f}) env-steps/s; "
                f"runs {fused[b]['run_s']:.2f} / {physics[b]['run_s']:.2f} / {replay[b]['run_s']:.2f} / "
                f"{full_solver[b]['run_s']:.2f} s")
            timings[f"run_batch_{b}"] = time.perf_counter() - t0
            del fused_job, physics_job, full_job

        # (c) MuJoCo C + NumPy controller, one thread; mujoco.rollout on all threads.
        t0 = time.perf_counter()
        loop = python_loop(body, TABLE1, loop_steps, chunks=6 if not quick else 3)
        timings["python_loop"] = time.perf_counter() - t0
        log(f"python loop: {loop['steps_per_s']:10.0f} steps/s (mj_step alone {loop['mj_step_only_steps_per_s']:.0f}, "
            f"walks at {loop['speed_m_s']:.2f} m/s)")
        # mujoco.rollout open loop, and the MuJoCo C closed loop beside it: at the rollout
        # batches timed in alternation (REPLAY_ROUNDS rounds, best of each), elsewhere alone.
        t0 = time.perf_counter()
        rollout: dict[int, dict[str, Any]] = {}
        closed: dict[int, dict[str, Any]] = {}
        paired: dict[int, list[float]] = {}  # closed loop / replay of each round, measured seconds apart
        c_config = dataclasses.replace(config, engine="mujoco")
        for b in sorted(set(rollout_batches) | (set(batches) if want_c else set())):
            job = _ClosedLoop(body, c_config, b) if want_c else None
            if job is not None:
                job.compile()  # the first call: sensor model, thread pool, code paths
            for _ in range(REPLAY_ROUNDS if b in rollout_batches else 1):
                r = m = None
                if b in rollout_batches:
                    r = _rollout(body, b, total_steps, nthread, controls)
                    if b not in rollout or r["replay_steps_per_s"] > rollout[b]["replay_steps_per_s"]:
                        rollout[b] = r
                if job is not None:
                    m = job.measure()
                    if b not in closed or m["steps_per_s"] > closed[b]["steps_per_s"]:
                        closed[b] = m
                if r is not None and m is not None:
                    paired.setdefault(b, []).append(m["steps_per_s"] / r["replay_steps_per_s"])
            if b in rollout:
                log(f"rollout  B={b:5d}: {rollout[b]['steps_per_s']:10.0f} steps/s on {nthread} threads "
                    f"(replayed walk {rollout[b]['replay_steps_per_s']:.0f})")
            if b in closed:
                log(f"mujoco   B={b:5d}: {closed[b]['steps_per_s']:10.0f} env-steps/s closed loop (MuJoCo C engine)")
        timings["rollout_and_mujoco_closed_loop"] = time.perf_counter() - t0

        # (d) compile: a new process with an empty persistent cache, then one with it filled.
        t0 = time.perf_counter()
        compile_spec = {"batch": compile_batch, "steps": steps, "mode": "compile"}
        cold, warm = {"first_call_s": math.nan, "batch": compile_batch, "where": "not run"}, {"first_call_s": math.nan}
        if want_mjx and quick:
            cold = {"batch": batches[0], "first_call_s": fused[batches[0]]["compile_s"], "where": "this process"}
            warm_cache = memory_cache
        elif want_mjx:
            log(f"compile: new process, empty persistent cache, B={compile_batch}")
            cold = _collect(_spawn({**compile_spec, "cache": cold_cache, "second": True}), "compile, empty cache")
            cold["where"] = "new process, empty persistent cache"
            warm_cache = cold_cache
            log(f"compile: first call {cold['first_call_s']:.1f} s; new process, warm persistent cache")
        if want_mjx:
            warm = _collect(_spawn({**compile_spec, "cache": warm_cache}), "compile, warm cache")
            warm["where"] = "new process, warm persistent cache"
            log(f"compile: warm-cache first call {warm['first_call_s']:.1f} s")
        timings["compile_subprocesses"] = time.perf_counter() - t0

        # (e) memory: peak RSS growth of one run in new processes at two batches.
        t0 = time.perf_counter()
        if not running and want_mjx:
            log(f"memory: new processes at B={list(memory_batches)}")
            running = {b: _spawn(spec) for b, spec in memory_specs.items()}
        mem = {b: _collect(p, f"memory B={b}") for b, p in running.items()}
        running = {}
        timings["memory_subprocesses"] = time.perf_counter() - t0
    finally:
        for p in running.values():
            p.kill()
            p.communicate()
        tmp.cleanup()

    bytes_per_set = math.nan
    if mem:
        lo, hi = memory_batches
        bytes_per_set = (mem[hi]["growth_bytes"] - mem[lo]["growth_bytes"]) / (hi - lo)
        log(f"memory: {bytes_per_set / 1e3:.1f} kB per set")

    fused_rate = {b: fused[b]["steps_per_s"] for b in fused}
    physics_rate = {b: physics[b]["steps_per_s"] for b in physics}
    replay_rate = {b: replay[b]["steps_per_s"] for b in replay}
    closed_rate = {b: closed[b]["steps_per_s"] for b in closed}
    rollout_rate = {b: r["steps_per_s"] for b, r in rollout.items()}
    rollout_replay_rate = {b: r["replay_steps_per_s"] for b, r in rollout.items()}
    ref_b = _at({b: 0.0 for b in batches}, REFERENCE_BATCH)[0]
    ref_fused = fused_rate.get(ref_b, math.nan)
    ref_closed = closed_rate.get(ref_b, math.nan)
    roll_b, ref_rollout = _at(rollout_rate, REFERENCE_BATCH)
    ref_replay = rollout_replay_rate[roll_b]
    overhead = {b: 1.0 - fused_rate[b] / physics_rate[b] for b in fused}
    overhead_replay = {b: 1.0 - fused_rate[b] / replay_rate[b] for b in fused}
    full_rate = {b: full_solver[b]["steps_per_s"] for b in full_solver}
    overhead_full = {b: 1.0 - fused_rate[b] / full_rate[b] for b in fused}
    best_rate, best_engine = max(((v, k) for k, v in (("mjx", ref_fused), ("mujoco", ref_closed)) if math.isfinite(v)),
                                 default=(math.nan, None))
    loop_rate = loop["steps_per_s"]
    ratios = {
        "reference_batch": ref_b,
        "rollout_batch": roll_b,
        "best_engine_over_rollout_replay": best_rate / ref_replay,
        "best_engine": best_engine,
        "fused_over_rollout_replay": ref_fused / ref_replay,
        "mujoco_over_rollout_replay": ref_closed / ref_replay,
        # the median over rounds of the closed loop against the replay timed just before it
        "mujoco_over_rollout_replay_paired": float(np.median(paired[roll_b])) if paired.get(roll_b) else math.nan,
        "mujoco_over_fused": ref_closed / ref_fused,
        "fused_over_rollout": ref_fused / ref_rollout,
        "controller_overhead": overhead,
        "controller_overhead_vs_replay": overhead_replay,
        "controller_overhead_vs_full_solver": overhead_full,
        "fused_over_python_loop": ref_fused / loop_rate,
        "mujoco_over_python_loop": ref_closed / loop_rate,
        "best_fused_over_python_loop": max(fused_rate.values(), default=math.nan) / loop_rate,
        "mjx_physics_over_rollout": physics_rate.get(ref_b, math.nan) / ref_rollout,
        "compile_cached_s": warm["first_call_s"],
    }
    meets = _meets_goals(ratios, engines)
    machine["loadavg_end"] = list(os.getloadavg())
    default_samples = SimConfig().steps(body)[2]
    result = {
        "fused_steps_per_s": fused_rate,
        "mujoco_closed_loop_steps_per_s": closed_rate,
        "mjx_physics_steps_per_s": physics_rate,
        "mjx_physics_replay_steps_per_s": replay_rate,
        "mjx_physics_full_solver_steps_per_s": full_rate,
        "python_loop_steps_per_s": loop["steps_per_s"],
        "rollout_steps_per_s": rollout_rate,
        "rollout_replay_steps_per_s": rollout_replay_rate,
        "compile_s": cold["first_call_s"],
        "compile_cached_s": warm["first_call_s"],
        "bytes_per_set": bytes_per_set,
        "record_bytes_per_set": RECORD_BYTES_PER_SAMPLE * samples,
        "record_bytes_per_set_default_config": RECORD_BYTES_PER_SAMPLE * default_samples,
        "ratios": ratios,
        "goals": dict(GOALS),
        "meets_goals": meets,
        "settings": {
            "quick": quick,
            "engines": list(engines),
            "batches": list(batches),
            "steps": total_steps,
            "dt": config.timestep(body),
            "recorded_samples": samples,
            "solver_iterations": int(body.mj_model.opt.iterations),
            "ls_iterations": int(body.mj_model.opt.ls_iterations),
            "k2_spread": list(K2_SPREAD),
            "python_loop_steps": loop["steps"],
            "rollout_threads": nthread,
            "rollout_control": "zero",
            "mjx_physics_control": "zero",
            "mjx_physics_replay_control": "NumpyController's controls in MuJoCo C (Table 1, seed 0), same for every env",
            "rollout_replay_control": "the same replayed controls, open loop in mujoco.rollout",
            "mujoco_closed_loop": "SimConfig(engine='mujoco'): the same sets as the fused rollout, MuJoCo C, threads",
            "replay_rounds": REPLAY_ROUNDS,
            "mjx_physics_full_solver": "the replayed controls, Newton tolerance 0 (no convergence stop)",
            "compile_batch": cold["batch"],
            "compile_measured_in": cold["where"],
            "memory_batches": list(memory_batches),
            "cache": cache,
            "model": body.source,
        },
        "detail": {
            "fused": fused,
            "mujoco_closed_loop": closed,
            "mujoco_over_rollout_replay_by_round": paired,
            "mjx_physics": physics,
            "mjx_physics_replay": replay,
            "mjx_physics_full_solver": full_solver,
            "python_loop": loop,
            "rollout": rollout,
            "compile_cold": cold,
            "compile_warm": warm,
            "memory": mem,
        },
        "machine": machine,
        "timings_s": timings,
        "wall_s": time.perf_counter() - start,
    }
    log(f"done in {result['wall_s']:.0f} s")
    return result


def _fmt_rate(x: float) -> str:
    return f"{x / 1e3:8.1f}k" if math.isfinite(x) else f"{'-':>9s}"


def _fmt_share(x: float, width: int) -> str:
    return f"{x * 100:{width}.1f} %" if math.isfinite(x) else f"{'-':>{width + 2}s}"


def format_report(result: dict[str, Any]) -> str:
    """A readable table of :func:`run_benchmark`'s result (also works on its JSON round trip)."""

    def by_batch(mapping: dict[Any, Any]) -> dict[int, Any]:
        return {int(k): v for k, v in mapping.items()}

    fused = by_batch(result["fused_steps_per_s"])
    closed = by_batch(result.get("mujoco_closed_loop_steps_per_s", {}))
    physics = by_batch(result["mjx_physics_steps_per_s"])
    replay = by_batch(result.get("mjx_physics_replay_steps_per_s", {}))
    rollout = by_batch(result["rollout_steps_per_s"])
    rollout_replay = by_batch(result.get("rollout_replay_steps_per_s", {}))
    ratios = result["ratios"]
    overhead = by_batch(ratios["controller_overhead"])
    overhead_replay = by_batch(ratios.get("controller_overhead_vs_replay", {}))
    full = by_batch(result.get("mjx_physics_full_solver_steps_per_s", {}))
    overhead_full = by_batch(ratios.get("controller_overhead_vs_full_solver", {}))
    meets = result.get("meets_goals", {})
    s, m = result["settings"], result["machine"]
    mark = lambda key: "not run" if meets.get(key, False) is None else ("ok" if meets.get(key) else "MISSED")  # noqa: E731
    na = float("nan")
    lines = [
        f"quadgait benchmark: {s['steps']} steps of {s['dt'] * 1e3:g} ms, solver {s['solver_iterations']}/"
        f"{s['ls_iterations']}, {m['cpu_count']} CPUs, {m['device']} x {m.get('devices', 1)} devices (<= {m.get('device_batch_max', '-')} sets each), jax {m['jax']}, mujoco {m['mujoco']}"
        + (" (quick: numbers not meaningful)" if s.get("quick") else ""),
        f"load average {m['loadavg_start'][0]:.1f} at start, {m.get('loadavg_end', [na])[0]:.1f} at end "
        "(rates are env-steps/s; compare ratios, not rates across runs)",
        "",
        "                     MJX physics alone                     controller overhead",
        "                                           replayed,",
        "     B  mjx fused  mujoco C  zero ctrl  replayed  all iterations   vs zero  vs replayed  vs all iterations",
    ]
    for b in sorted(set(fused) | set(closed)):
        lines.append(
            f"{b:6d}  {_fmt_rate(fused.get(b, na))}  {_fmt_rate(closed.get(b, na))}  {_fmt_rate(physics.get(b, na))}  "
            f"{_fmt_rate(replay.get(b, na))}  {_fmt_rate(full.get(b, na))}       {_fmt_share(overhead.get(b, na), 7)}  "
            f"{_fmt_share(overhead_replay.get(b, na), 8)}  {_fmt_share(overhead_full.get(b, na), 12)}"
        )
    lines.append("")
    loop = result["python_loop_steps_per_s"]
    lines.append(f"python loop (mj_step + the controller in NumPy, 1 thread): {_fmt_rate(loop)} steps/s")
    for b in sorted(rollout):
        lines.append(
            f"mujoco.rollout open loop, B={b}, {s['rollout_threads']} threads: {_fmt_rate(rollout[b])} zero ctrl, "
            f"{_fmt_rate(rollout_replay.get(b, na))} replayed"
        )
    lines += [
        f"compile, first call of B={s['compile_batch']} ({s.get('compile_measured_in', 'new process')}): "
        f"{result['compile_s']:.1f} s; in a new process with a warm persistent cache: {result['compile_cached_s']:.1f} s",
        f"memory: {result['bytes_per_set'] / 1e3:.1f} kB per set measured (B {s['memory_batches'][0]} vs "
        f"{s['memory_batches'][1]}); recording {result['record_bytes_per_set'] / 1e3:.1f} kB here, "
        f"{result['record_bytes_per_set_default_config'] / 1e3:.1f} kB at the default 4 s window",
        "",
        f"goals (B={ratios['reference_batch']}; rollout at B={ratios['rollout_batch']}):",
        f"  best engine / replay    {ratios.get('best_engine_over_rollout_replay', na):7.2f}   goal "
        f"{GOALS['best_engine_over_rollout_replay']:>22}  {mark('best_engine_over_rollout_replay')}  "
        f"(best: {ratios.get('best_engine')}; mujoco C {ratios.get('mujoco_over_rollout_replay', na):.2f}, "
        f"median of rounds {ratios.get('mujoco_over_rollout_replay_paired', na):.2f})",
        f"  mjx fused / replay      {ratios.get('fused_over_rollout_replay', na):7.2f}   goal "
        f"{GOALS['fused_over_rollout_replay']:>22}  {mark('fused_over_rollout_replay')}",
        f"  controller overhead     {max(overhead.values(), default=na) * 100:6.1f}%   goal "
        f"{GOALS['controller_overhead']:>22}  "
        f"{mark('controller_overhead')}  (max vs replayed: {_fmt_share(max(overhead_replay.values(), default=na), 0)}, "
        f"vs all iterations: {_fmt_share(max(overhead_full.values(), default=na), 0)})",
        f"  mjx fused / python loop {ratios['fused_over_python_loop']:7.2f}   goal {GOALS['fused_over_python_loop']:>22}  "
        f"{mark('fused_over_python_loop')}",
        f"  mujoco C / python loop  {ratios.get('mujoco_over_python_loop', na):7.2f}   goal "
        f"{GOALS['mujoco_over_python_loop']:>22}  {mark('mujoco_over_python_loop')}",
        f"  compile, warm cache     {ratios['compile_cached_s']:6.2f}s   goal {GOALS['compile_cached_s']:>22}  "
        f"{mark('compile_cached_s')}",
        f"wall time {result['wall_s']:.0f} s",
    ]
    return "\n".join(lines)


def _main(argv: Sequence[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m quadgait.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.child:
        with contextlib.redirect_stdout(sys.stderr):
            out = _child(json.loads(args.child))
        print(json.dumps(out), flush=True)
        return 0
    result = run_benchmark(quick=args.quick)
    print(json.dumps(result) if args.json else format_report(result))
    return 0


if __name__ == "__main__":
    sys.exit(_main())
