"""The benchmark run (:func:`run_benchmark`) and its report (:func:`format_report`); ``main`` is
``python -m quadgait.bench``."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from quadgait.bench.child import (
    at_batch,
    child,
    collect,
    current_cache_dir,
    machine_info,
    meets_goals,
    spawn,
)
from quadgait.bench.loops import (
    ClosedLoop,
    Physics,
    batch_versus_rollout,
    bench_config,
    log_line,
    part_shares,
    predicted_scaling,
    python_loop,
    replay_controls,
    rollout_open_loop,
)
from quadgait.bench.settings import (
    COMPILE_BATCH,
    DEFAULT_BATCHES,
    DEFAULT_STEPS,
    ENGINES,
    GOALS,
    K2_SPREAD,
    MEMORY_BATCHES,
    PYTHON_LOOP_STEPS,
    QUICK,
    REFERENCE_BATCH,
    REPLAY_ROUNDS,
    ROLLOUT_BATCHES,
    SCALING_CORES,
    SCALING_PARTS,
)
from quadgait.execution import Execution, using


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
    log = (lambda msg: log_line(msg, start)) if progress else (lambda msg: None)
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
    machine = machine_info()
    cache = current_cache_dir()
    timings: dict[str, float] = {}
    log(f"batches {list(batches)}, {total_steps} steps, {nthread} threads, persistent cache {cache}")

    tmp = tempfile.TemporaryDirectory(prefix="quadgait-bench-")
    cold_cache = os.path.join(tmp.name, "jax")
    memory_cache = cache if cache != "off" else os.path.join(tmp.name, "jax-memory")
    memory_specs = {b: {"batch": b, "steps": steps, "cache": memory_cache, "mode": "memory"} for b in memory_batches}
    running: dict[Any, subprocess.Popen] = {}
    try:
        if quick and want_mjx:  # overlap the memory processes with everything else
            running = {b: spawn(spec) for b, spec in memory_specs.items()}

        # (a-b) per batch: warm both with a first call (the persistent cache may serve
        # them), then time the fused rollout and physics alone side by side.
        fused, physics, replay, full_solver = {}, {}, {}, {}
        controls = replay_controls(body, TABLE1, total_steps)
        full_config = dataclasses.replace(config, solver_tolerance=0.0)  # no step stops on convergence
        for b in batches if want_mjx else ():
            t0 = time.perf_counter()
            fused_job, physics_job = ClosedLoop(body, config, b), Physics(body, config, b, total_steps, controls)
            full_job = Physics(body, full_config, b, total_steps, controls)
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
        workers: dict[int, dict[int, dict[str, Any]]] = {}  # batch -> worker processes -> the closed loop in them
        worker_counts = tuple(sorted({1, nthread}))
        c_config = dataclasses.replace(config, engine="mujoco")
        for b in sorted(set(rollout_batches) | (set(batches) if want_c else set())):
            job = ClosedLoop(body, c_config, b) if want_c else None
            if job is not None:
                job.compile()  # the first call: sensor model, thread pool, code paths
                if b in rollout_batches:
                    for w in worker_counts:  # start the worker processes, load the kernel in them
                        with using(Execution(workers=w, kind="process")):
                            job.call()
            for _ in range(REPLAY_ROUNDS if b in rollout_batches else 1):
                r = m = None
                if b in rollout_batches:
                    r = rollout_open_loop(body, b, total_steps, nthread, controls)
                    if b not in rollout or r["replay_steps_per_s"] > rollout[b]["replay_steps_per_s"]:
                        rollout[b] = r
                if job is not None:
                    m = job.measure()
                    if b not in closed or m["steps_per_s"] > closed[b]["steps_per_s"]:
                        closed[b] = m
                if r is not None and m is not None:
                    paired.setdefault(b, []).append(m["steps_per_s"] / r["replay_steps_per_s"])
                    for w in worker_counts:
                        with using(Execution(workers=w, kind="process")):
                            mw = job.measure()
                        if w not in workers.setdefault(b, {}) or mw["steps_per_s"] > workers[b][w]["steps_per_s"]:
                            workers[b][w] = mw
            if b in rollout:
                log(f"rollout  B={b:5d}: {rollout[b]['steps_per_s']:10.0f} steps/s on {nthread} threads "
                    f"(replayed walk {rollout[b]['replay_steps_per_s']:.0f})")
            if b in closed:
                log(f"mujoco   B={b:5d}: {closed[b]['steps_per_s']:10.0f} env-steps/s closed loop (MuJoCo C engine)")
            for w, mw in workers.get(b, {}).items():
                log(f"mujoco   B={b:5d}: {mw['steps_per_s']:10.0f} env-steps/s in {w} worker process(es)")
        timings["rollout_and_mujoco_closed_loop"] = time.perf_counter() - t0

        # (f) scaling of the MuJoCo C engine: per-step time shares of one part on one thread, the model's
        # prediction for more cores from them, and the stateful mujoco.batch.Batch against rollout's steps.
        shares: dict[int, dict[str, float]] = {}
        shares_numpy: dict[int, dict[str, float]] = {}
        predicted: dict[int, dict[str, float]] = {}
        stateful: dict[str, float] = {}
        if want_c:
            t0 = time.perf_counter()
            parts = QUICK["scaling_parts"] if quick else SCALING_PARTS
            shares = part_shares(body, c_config, parts)
            shares_numpy = part_shares(body, c_config, parts, kernel="numpy")
            ref_batch = max(parts) if quick else REFERENCE_BATCH
            predicted = predicted_scaling(shares, ref_batch, SCALING_CORES)
            for p, sh in shares.items():
                log(f"shares   P={p:5d}: physics {sh['physics_ms']:.3f} ms, kernel {sh['kernel_ms']:.3f} ms, "
                    f"python {sh['python_ms']:.3f} ms per step (GIL held {sh['gil_share'] * 100:.1f} %)")
            stateful = batch_versus_rollout(body, rollout_batches[-1], total_steps, nthread, controls)
            log(f"stateful batch: {stateful['batch_step_steps_per_s']:.0f} steps/s against rollout's "
                f"{stateful['rollout_nstep1_steps_per_s']:.0f} one step per call")
            timings["scaling"] = time.perf_counter() - t0

        # (d) compile: a new process with an empty persistent cache, then one with it filled.
        t0 = time.perf_counter()
        compile_spec = {"batch": compile_batch, "steps": steps, "mode": "compile"}
        cold, warm = {"first_call_s": math.nan, "batch": compile_batch, "where": "not run"}, {"first_call_s": math.nan}
        if want_mjx and quick:
            cold = {"batch": batches[0], "first_call_s": fused[batches[0]]["compile_s"], "where": "this process"}
            warm_cache = memory_cache
        elif want_mjx:
            log(f"compile: new process, empty persistent cache, B={compile_batch}")
            cold = collect(spawn({**compile_spec, "cache": cold_cache, "second": True}), "compile, empty cache")
            cold["where"] = "new process, empty persistent cache"
            warm_cache = cold_cache
            log(f"compile: first call {cold['first_call_s']:.1f} s; new process, warm persistent cache")
        if want_mjx:
            warm = collect(spawn({**compile_spec, "cache": warm_cache}), "compile, warm cache")
            warm["where"] = "new process, warm persistent cache"
            log(f"compile: warm-cache first call {warm['first_call_s']:.1f} s")
        timings["compile_subprocesses"] = time.perf_counter() - t0

        # (e) memory: peak RSS growth of one run in new processes at two batches.
        t0 = time.perf_counter()
        if not running and want_mjx:
            log(f"memory: new processes at B={list(memory_batches)}")
            running = {b: spawn(spec) for b, spec in memory_specs.items()}
        mem = {b: collect(p, f"memory B={b}") for b, p in running.items()}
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
    ref_b = at_batch({b: 0.0 for b in batches}, REFERENCE_BATCH)[0]
    ref_fused = fused_rate.get(ref_b, math.nan)
    ref_closed = closed_rate.get(ref_b, math.nan)
    roll_b, ref_rollout = at_batch(rollout_rate, REFERENCE_BATCH)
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
    ref_workers = workers.get(roll_b, {})
    ratios["workers_over_rollout_replay"] = (ref_workers[max(ref_workers)]["steps_per_s"] / ref_replay
                                             if ref_workers else math.nan)
    ratios["threads_over_rollout_replay"] = ref_closed / ref_replay
    for n in (16, 64):
        ratios[f"predicted_over_physics_{n}_cores"] = predicted.get(n, {}).get("processes_over_physics", math.nan)
    meets = meets_goals(ratios, engines)
    machine["loadavg_end"] = list(os.getloadavg())
    default_samples = SimConfig().steps(body)[2]
    result = {
        "fused_steps_per_s": fused_rate,
        "mujoco_closed_loop_steps_per_s": closed_rate,
        "mujoco_workers_steps_per_s": {b: {w: v["steps_per_s"] for w, v in ws.items()} for b, ws in workers.items()},
        "mujoco_part_shares": shares,
        "mujoco_part_shares_numpy_step": shares_numpy,
        "mujoco_predicted_scaling": predicted,
        "mujoco_stateful_batch": stateful,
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
    workers = {int(b): {int(w): v for w, v in ws.items()} for b, ws in result.get("mujoco_workers_steps_per_s", {}).items()}
    for b, ws in sorted(workers.items()):
        lines.append(f"mujoco C closed loop, B={b}: {_fmt_rate(closed.get(b, na))} in {s['rollout_threads']} threads; "
                     + ", ".join(f"{_fmt_rate(v).strip()} in {w} worker process{'es' if w > 1 else ''}" for w, v in sorted(ws.items())))
    shares = {int(p): v for p, v in result.get("mujoco_part_shares", {}).items()}
    if shares:
        lines += ["", "MuJoCo C, one part of P sets on one thread, per step (ms): physics (GIL released), compiled step, "
                  "rest of the loop; the GIL-held share is (step + rest) / all"]
        numpy_step = {int(p): v for p, v in result.get("mujoco_part_shares_numpy_step", {}).items()}
        lines += [f"  P={p:5d}  physics {v['physics_ms']:7.3f}  step {v['kernel_ms']:6.3f}  rest {v['python_ms']:6.3f}  "
                  f"GIL held {v['gil_share'] * 100:5.1f} %"
                  + (f"   (the step in NumPy: {numpy_step[p]['kernel_ms']:.3f} ms, GIL held "
                     f"{numpy_step[p]['gil_share'] * 100:.1f} %)" if p in numpy_step else "")
                  for p, v in sorted(shares.items())]
    predicted = {int(n): v for n, v in result.get("mujoco_predicted_scaling", {}).items()}
    if predicted:
        lines += ["model (quadgait.bench.loops.predicted_scaling): t = physics + step + rest, g = step + rest per step of a "
                  "part of P = B/N; N threads N P / max(t, N g), N processes N P / t; as a fraction of physics alone"]
        lines += [f"  N={n:3d} (P={v['part']:5d})  threads {_fmt_rate(v['threads_steps_per_s'])} = "
                  f"{v['threads_over_physics']:.2f} x   processes {_fmt_rate(v['processes_steps_per_s'])} = "
                  f"{v['processes_over_physics']:.2f} x" for n, v in sorted(predicted.items())]
    stateful = result.get("mujoco_stateful_batch") or {}
    if stateful:
        lines.append(f"mujoco.batch.Batch step(): {_fmt_rate(stateful['batch_step_steps_per_s'])} against mujoco.rollout "
                     f"one step per call {_fmt_rate(stateful['rollout_nstep1_steps_per_s'])} "
                     f"({stateful['batch_over_rollout']:.2f} x), {stateful['nthread']} threads")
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
        f"  mujoco C workers/replay {ratios.get('workers_over_rollout_replay', na):7.2f}   goal "
        f"{GOALS['workers_over_rollout_replay']:>22}  {mark('workers_over_rollout_replay')}  "
        f"(threads {ratios.get('threads_over_rollout_replay', na):.2f})",
        f"  model, 16 cores         {ratios.get('predicted_over_physics_16_cores', na):7.2f}   goal "
        f"{GOALS['predicted_over_physics_16_cores']:>22}  {mark('predicted_over_physics_16_cores')}",
        f"  model, 64 cores         {ratios.get('predicted_over_physics_64_cores', na):7.2f}   goal "
        f"{GOALS['predicted_over_physics_64_cores']:>22}  {mark('predicted_over_physics_64_cores')}",
        f"wall time {result['wall_s']:.0f} s",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m quadgait.bench",
                                 description="Throughput of both engines' closed loops against their baselines.")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.child:
        with contextlib.redirect_stdout(sys.stderr):
            out = child(json.loads(args.child))
        print(json.dumps(out), flush=True)
        return 0
    result = run_benchmark(quick=args.quick)
    print(json.dumps(result) if args.json else format_report(result))
    return 0
