"""The benchmark's subprocesses (compile time with a cold or warm persistent cache, peak memory)
and what it records of the machine and the goals."""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import Any

from quadgait.bench.loops import ClosedLoop, bench_config
from quadgait.bench.settings import CHILD_TIMEOUT_S, GOAL_LIMITS

# --- subprocesses: compile time with a cold / warm persistent cache, peak memory ------

def child(spec: dict[str, Any]) -> dict[str, Any]:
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

    job = ClosedLoop(default_body(), bench_config(spec["steps"]), spec["batch"])
    out: dict[str, Any] = {"batch": spec["batch"], "mode": spec["mode"]}
    if spec["mode"] == "memory":
        out["compile_s"] = job.compile()
        out["rss_after_compile_kb"] = _status_kb("VmRSS")
        out["trimmed"] = _malloc_trim()
        out["hwm_reset"] = _reset_hwm()
        out["rss_before_kb"] = _status_kb("VmRSS")
        r = job.call()
        out["hwm_kb"] = _status_kb("VmHWM")
        out["growth_bytes"] = (out["hwm_kb"] - out["rss_before_kb"]) * 1024
        out["env_steps"] = r.env_steps
        return out
    t0 = time.perf_counter()
    r = job.call()
    out["first_call_s"] = time.perf_counter() - t0
    out["env_steps"] = r.env_steps
    if spec.get("second"):
        t0 = time.perf_counter()
        job.call()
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


def spawn(spec: dict[str, Any]) -> subprocess.Popen:
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return subprocess.Popen(
        [sys.executable, "-m", "quadgait.bench", "--child", json.dumps(spec)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def collect(proc: subprocess.Popen, what: str) -> dict[str, Any]:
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


def current_cache_dir() -> str:
    """The main process's persistent cache dir ("off" when none), enabling quadgait's default."""
    import jax

    from quadgait.cache import enable_compilation_cache

    current = jax.config.jax_compilation_cache_dir
    if not current:
        enabled = enable_compilation_cache()
        current = str(enabled) if enabled is not None else None
    return str(current) if current else "off"


# --- the benchmark ----------------------------------------------------------------

def machine_info() -> dict[str, Any]:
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


def at_batch(mapping: dict[int, float], batch: int) -> tuple[int, float]:
    """(batch, value) at ``batch``, else at the largest batch present."""
    if batch in mapping:
        return batch, mapping[batch]
    key = max(mapping)
    return key, mapping[key]


def meets_goals(ratios: dict[str, Any], engines: Sequence[str]) -> dict[str, bool | None]:
    """Each goal of :data:`GOAL_LIMITS` met (at every batch for a ratio by batch); None where its engine was not run."""
    meets: dict[str, bool | None] = {}
    for name, (op, limit, _, engine) in GOAL_LIMITS.items():
        values = ratios[name].values() if isinstance(ratios[name], dict) else [ratios[name]]
        met = all(v >= limit if op == ">=" else v < limit for v in values)
        meets[name] = None if engine is not None and engine not in engines else met
    return meets

