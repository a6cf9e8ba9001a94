"""Run a sweep's chunks on a Ray cluster (optional dependency: ``pip install -e '.[ray]'``).

Point a sweep at a cluster with ``quadgait sweep ... --ray ADDRESS``, or from Python::

    from quadgait.workflows.distributed import ray_map_chunks
    run_sweep(spec, out, map_chunks=ray_map_chunks("auto"))

``ADDRESS`` is what :func:`ray.init` takes: ``auto`` (the cluster this machine belongs
to, after ``ray start``), ``HOST:6379`` (a head node's GCS port), ``ray://HOST:10001``
(Ray Client), or ``local``: a throwaway Ray instance on this machine, started for the
sweep and stopped at its end. If this process is already connected to Ray, that
connection is used (and left open).

Every pending chunk becomes one Ray task that runs :func:`quadgait.workflows.sweep.run_chunk`;
tables come back to this process as they finish, in any order, and are written here
(atomically, one file per chunk), so the output is the same directory a local run
makes, bit for bit, and it resumes the same way. At most ``max_in_flight`` tasks are
submitted at a time (by default twice as many as the cluster runs at once), the next
one as each finishes.

What to expect per worker: a worker process compiles the sweep's rollout once per
sweep shape (chunk size, duration, body), from its node's persistent JAX cache when it
has one (``$QUADGAIT_CACHE`` or ~/.cache/quadgait/jax, as seen by the worker), then runs
chunks back to back. A worker splits each chunk over as many CPU devices as the driver
does (``QUADGAIT_CPU_DEVICES`` in its environment; :mod:`quadgait.devices`), so its
numbers equal a local run's, and asks Ray for that many CPUs per chunk by default: on
nodes with as many cores as the driver's machine, one chunk per node at a time. Ray makes a fresh set of
worker processes for each sweep (each driver is its own job), so each sweep pays the
compile (or cache load) once per worker.

The cluster's nodes need the driver's environment: the same quadgait version, jax,
mujoco; a sweep with ``model = PATH`` needs that file at the same path on every node.
Workers check both (a different version or model file fails the sweep, it does not
silently mix results). Ray >= 2.61 enables token authentication: the driver needs the
cluster's token (``RAY_AUTH_TOKEN`` or ~/.ray/auth_token).

Faults: a worker process or node that dies mid-chunk makes Ray rerun that chunk
(``max_retries`` times at most); an exception raised by the chunk's own code (bad input)
is not retried and fails the sweep with its message. On Ctrl-C (or a failed chunk) no
more tasks are submitted and finished chunks stay on disk; a rerun resumes. Tasks in
flight are not cancelled: ``ray.cancel`` races a task that is finishing and crashes
the driver in Ray 2.61 ("Check failed: ... Tried to complete task that was not
pending": 2 of 15 interrupted sweeps with ``force=True``, 2 of 15 without; 0 of 15
without cancelling). When this call connected, it disconnects, which ends the Ray job and its
workers (through Ray Client, ``ray://``, once the client server lets the session go, which
may take a while; not tested here); on a connection it borrowed (``ray.init`` done before), the at most
``max_in_flight`` submitted tasks run out and their results are dropped.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import logging
import math
import operator
import warnings
from collections.abc import Iterator
from typing import Any

from quadgait import devices as devices_mod
from quadgait._version import __version__
from quadgait.errors import QuadgaitError
from quadgait.workflows.sweep import ChunkMap, SweepError, SweepSpec

__all__ = ["ray_map_chunks", "ray_session", "cluster_cpus"]

_NO_RAY = "--ray needs the optional dependency ray: pip install -e '.[ray]'"


def _import_ray():
    try:
        import ray
    except ImportError:
        raise QuadgaitError(_NO_RAY) from None
    return ray


def _first_line(text: object) -> str:
    lines = [s.strip() for s in str(text).strip().splitlines() if s.strip()]
    return lines[0] if lines else ""


# --- worker side -----------------------------------------------------------------------


@functools.lru_cache(maxsize=4)
def _worker_body(model: str | None):
    """The body, loaded once per worker process (compiled functions are cached per Body object)."""
    from quadgait.body import default_body, load

    return load(model) if model else default_body()


def _run_on_worker(spec: SweepSpec, sets, expect: tuple[str, str | None]):
    """One chunk, in a Ray worker: ``(attrs, table)`` (attrs separately: pickling may drop them)."""
    from quadgait.cache import enable_compilation_cache
    from quadgait.workflows.sweep import run_chunk

    enable_compilation_cache()
    version, model_sha = expect
    if version != __version__:
        raise SweepError(f"the worker runs quadgait {__version__}, the driver {version}: install the same version")
    body = _worker_body(spec.model)
    if model_sha is not None and body.xml_hash != model_sha:
        raise SweepError(f"model file {spec.model or '(bundled)'!r} differs between the driver and the worker")
    table = run_chunk(spec, sets, body)
    return dict(table.attrs), table


# --- driver side -----------------------------------------------------------------------


def _connect(ray, address: str) -> bool:
    """Connect (or start ``local``); True when this call did, so the caller shuts it down."""
    if ray.is_initialized():
        return False
    try:
        if address == "local":
            with warnings.catch_warnings():  # Ray starts its processes with fork+exec, which is safe
                warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
                ray.init(address="local", include_dashboard=False, logging_level=logging.WARNING)
        else:
            ray.init(address=address, logging_level=logging.WARNING)
    except Exception as e:  # ConnectionError, RuntimeError, ValueError, AuthenticationError...
        raise SweepError(f"cannot connect to the Ray cluster at {address!r}: {_first_line(e)}") from None
    return True


def _describe(k: int, sets) -> str:
    ids = sets.index
    return f"chunk {k} (sets {ids[0]}-{ids[-1]})" if len(ids) else f"chunk {k}"


def _result(ray, ref, what: str, max_retries: int):
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as e:  # the chunk's own code raised: not retried
        cause = getattr(e, "cause", None) or e
        msg = _first_line(cause)
        if not isinstance(cause, QuadgaitError):
            msg = f"{type(cause).__name__}: {msg}"
        raise SweepError(f"{what} failed on a Ray worker: {msg}") from None
    except ray.exceptions.RayError as e:  # worker/node died more than max_retries times, cancelled, ...
        raise SweepError(f"{what} failed on the Ray cluster (max_retries={max_retries}): "
                         f"{type(e).__name__}: {_first_line(e)}") from None


def ray_map_chunks(
    address: str,
    *,
    max_retries: int = 3,
    num_cpus_per_task: float | None = None,
    max_in_flight: int | None = None,
) -> ChunkMap:
    """A ``map_chunks`` for :func:`quadgait.workflows.sweep.run_sweep` that runs each chunk as a Ray task.

    ``address``: ``"local"`` starts (and at the end stops) a Ray instance on this machine;
    anything else (``"auto"``, ``"HOST:PORT"``, ``"ray://HOST:PORT"``) connects to a
    running cluster. ``max_retries``: reruns of a chunk whose worker died (exceptions of
    the chunk's own code are never retried). ``num_cpus_per_task``: Ray CPUs per chunk
    (default: this process's CPU device count, :func:`quadgait.devices.count`, which each
    worker also splits its chunk over, so that its numbers equal a local run's).
    ``max_in_flight``: tasks submitted and not yet collected, at most (default: twice
    the chunks the cluster's CPUs run at once when the sweep starts, at least 2; give
    more on a cluster that autoscales).

    Raises :class:`~quadgait.errors.QuadgaitError` at once when ray is not installed.
    """
    ray = _import_ray()
    if not (isinstance(max_retries, int) and max_retries >= 0):
        raise QuadgaitError(f"max_retries must be an integer >= 0, got {max_retries!r}")
    device_count = devices_mod.count()
    cpus = float(device_count) if num_cpus_per_task is None else num_cpus_per_task
    if not cpus > 0:
        raise QuadgaitError(f"num_cpus_per_task must be > 0, got {num_cpus_per_task!r}")
    if max_in_flight is not None:
        try:
            ok = not isinstance(max_in_flight, bool) and operator.index(max_in_flight) >= 1
        except TypeError:
            ok = False
        if not ok:
            raise QuadgaitError(f"max_in_flight must be an integer >= 1, got {max_in_flight!r}")
        max_in_flight = operator.index(max_in_flight)

    def map_chunks(spec: SweepSpec, blocks: list[tuple[int, Any]], body) -> Iterator[tuple[int, Any]]:
        if not blocks:
            return
        started = _connect(ray, address)
        try:
            # (math.floor of the quotient with a margin: 1.0 // 0.1 is 9.0 in floats)
            slots = math.floor(float(ray.cluster_resources().get("CPU", 0)) / cpus + 1e-9)
            window = max_in_flight or max(2, 2 * slots)
            # A worker splits its chunk over as many CPU devices as this process does
            # (quadgait.devices): the same per-device shape, hence the same numbers.
            devices = {"QUADGAIT_CPU_DEVICES": str(device_count)}
            task = ray.remote(num_cpus=cpus, max_retries=max_retries, retry_exceptions=False,
                              runtime_env={"env_vars": devices})(_run_on_worker)
            spec_ref = ray.put(spec.resolved())
            expect = (__version__, body.xml_hash if body is not None else None)
            waiting = iter(blocks)
            pending: dict[Any, tuple[int, str]] = {}  # task -> (chunk index, description)
            while True:
                for k, sets in itertools.islice(waiting, window - len(pending)):
                    # Named tasks: the worker's process title reads "ray::quadgait chunk k".
                    ref = task.options(name=f"quadgait chunk {k}").remote(spec_ref, sets, expect)
                    pending[ref] = (k, _describe(k, sets))
                if not pending:
                    break
                refs = list(pending)
                # Short waits keep Ctrl-C responsive; then take every result that is ready.
                ready, _ = ray.wait(refs, num_returns=1, timeout=0.25)
                if ready:
                    ready, _ = ray.wait(refs, num_returns=len(refs), timeout=0)
                failed: SweepError | None = None
                for ref in ready:  # every finished chunk is written, then the first failure raised
                    k, what = pending.pop(ref)
                    try:
                        attrs, table = _result(ray, ref, what, max_retries)
                    except SweepError as e:
                        failed = failed or e
                        continue
                    table.attrs.update(attrs)
                    yield k, table
                if failed is not None:
                    raise failed
            # On a failed chunk, Ctrl-C or the consumer closing us, nothing is cancelled
            # (see the module docstring: ray.cancel can crash the driver).
        finally:
            if started:
                ray.shutdown()

    return map_chunks


@contextlib.contextmanager
def ray_session(address: str, **options: Any) -> Iterator[ChunkMap]:
    """A :func:`ray_map_chunks` whose connection lasts the whole ``with`` block: for a search's or an
    atlas's generations, which would otherwise connect (or start ``local``) once per generation and
    make each a new Ray job whose workers load everything again. Disconnects at the end when it connected.
    """
    ray = _import_ray()
    started = _connect(ray, address)
    try:
        yield ray_map_chunks(address, **options)
    finally:
        if started:
            ray.shutdown()


def cluster_cpus(address: str) -> int:
    """CPUs the Ray cluster at ``address`` offers (connects briefly unless already connected)."""
    ray = _import_ray()
    started = _connect(ray, address)
    try:
        return int(ray.cluster_resources().get("CPU", 0))
    finally:
        if started:
            ray.shutdown()
