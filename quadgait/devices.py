"""Splitting a batch over the host's CPU cores: one XLA CPU device per core, ``pmap`` over them.

XLA runs a vmapped rollout on about one CPU core, while ``mujoco.rollout`` uses every core.
JAX can present the host as several CPU devices (``jax_num_cpu_devices``); :func:`map_batch`
then cuts a batch into equal per-device parts and runs them side by side with ``jax.pmap``
(the speed-up is in docs/performance.md, "Design choices").

:func:`configure` must run before JAX creates its CPU backend (before the first JAX
operation of the process); ``import quadgait`` does it. After that it changes nothing
and the process keeps the devices it has (one, unless the user asked for more).
``QUADGAIT_CPU_DEVICES=1`` keeps one device; ``=N`` asks for N.

Per-device part at most :data:`DEVICE_BATCH_MAX` = 32 sets; a bigger batch runs as the
fewest calls that allows, its sets spread evenly over them (96 sets on 2 devices: 2 calls of
2 x 24), queued asynchronously: a part of 32 still fits a core's cache, which larger parts do
not, and XLA 0.10 deadlocked with 2 CPU devices at 256 and 512 sets per device
(docs/performance.md, "Design choices").

On a GPU (one device) the whole batch goes in one call, as before.

Numbers depend on the per-device shape and the device count (XLA picks kernels by shape
and compiles a pmapped program apart from a jitted one): the same batch and device count
give bit-identical results, another device count agrees to float32 rounding (measured
~1e-7 relative after 3 s). Sweeps record the device count and refuse to resume under
another; :func:`layout` says which shape ran.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["CHUNK_CALLS", "DEVICE_BATCH_MAX", "ENV_VAR", "configure", "count", "layout", "map_batch", "preferred_batch", "usable_cores"]

DEVICE_BATCH_MAX = 32
CHUNK_CALLS = 4  # a sweep chunk of preferred_batch() sets runs as this many calls
ENV_VAR = "QUADGAIT_CPU_DEVICES"
JAX_ENV_VAR = "JAX_NUM_CPU_DEVICES"  # jax_num_cpu_devices, read by JAX at import


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity), else the machine's count."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def configure(n: int | None = None) -> bool:
    """Ask JAX for ``n`` CPU devices (``$QUADGAIT_CPU_DEVICES``, else the usable cores).

    True when set; False when JAX's backend already runs (nothing changes then) or the
    value is not a positive integer.

    Before JAX is imported this only sets ``$JAX_NUM_CPU_DEVICES`` (JAX reads it when it
    is imported), so ``import quadgait`` does not import JAX (``quadgait --help`` stays
    fast); child processes inherit that variable. Once JAX is imported it sets
    ``jax_num_cpu_devices`` through ``jax.config``.
    """
    if n is None:
        text = os.environ.get(ENV_VAR, "").strip()
        try:
            n = int(text) if text else usable_cores()
        except ValueError:
            return False
    if n < 1:
        return False
    if "jax" not in sys.modules:  # JAX reads its flags from the environment when imported
        os.environ[JAX_ENV_VAR] = str(int(n))
        return True
    import jax

    try:
        jax.config.update("jax_num_cpu_devices", int(n))
    except RuntimeError:  # the backend exists already: keep what it has
        return False
    return True


def count() -> int:
    """The devices a batch is split over: the default backend's local devices (1 on one GPU)."""
    import jax

    return jax.local_device_count()


def layout(batch: int, devices: int | None = None) -> tuple[int, int, int]:
    """(devices, sets per device per call, calls) for a batch of ``batch`` sets.

    As few calls as parts of at most :data:`DEVICE_BATCH_MAX` allow, the sets spread evenly
    over them: fewer than ``devices x calls`` padding sets in all, at the end of the last call.
    """
    n = count() if devices is None else devices
    if n <= 1:
        return 1, batch, 1
    calls = math.ceil(batch / (n * DEVICE_BATCH_MAX))
    return n, math.ceil(batch / (n * calls)), calls


def preferred_batch() -> int:
    """Sets per sweep chunk: :data:`CHUNK_CALLS` calls that fill every device with a full part (256 on 2 cores)."""
    n = count()
    return n * DEVICE_BATCH_MAX * CHUNK_CALLS if n > 1 else 256


def map_batch(
    single: Callable[..., Any], parallel: Callable[..., Any], args: tuple[Any, ...], batch: int,
    devices: int | None = None,
) -> Any:
    """``single(*args)`` for pytrees ``args`` with a leading batch axis of ``batch``, split over devices.

    ``single`` is the jitted batched function (vmapped over axis 0), called once when
    there is one device; ``parallel`` is ``jax.pmap`` of the same vmapped function, called
    on [n, per] parts, the last call padded with copies of the last set. Returns NumPy
    arrays with the leading axis ``batch``.
    """
    import jax

    n, per, calls = layout(batch, devices)
    if n == 1:
        return jax.tree_util.tree_map(np.asarray, single(*args))
    size = n * per
    pad = np.minimum(np.arange(size * calls), batch - 1)
    host = jax.tree_util.tree_map(np.asarray, args)
    outs = []
    for c in range(calls):  # dispatched asynchronously: the calls queue up
        idx = pad[c * size : (c + 1) * size]
        part = jax.tree_util.tree_map(lambda x, i=idx: x[i].reshape((n, per) + x.shape[1:]), host)
        outs.append(parallel(*part))
    flat = [jax.tree_util.tree_map(lambda x: np.asarray(x).reshape((size,) + x.shape[2:]), o) for o in outs]
    joined = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=0), *flat) if calls > 1 else flat[0]
    return jax.tree_util.tree_map(lambda x: x[:batch], joined)

