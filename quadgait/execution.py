"""How a MuJoCo C batch runs on this machine: how many parallel parts, in threads or worker processes, which kernel.

One setting for every verb (``--workers N``, ``--worker-kind``; from Python :func:`using`), read
by :func:`quadgait.engines.mujoco_c.run` when it starts a batch. It never changes a number: the
parts are independent and every set's numbers are the same whichever part, thread or process
runs it (tests/test_workers.py). The MJX engine splits over XLA devices instead
(:mod:`quadgait.devices`).

- ``workers``: parallel parts of a batch (None: the usable cores).
- ``kind``: ``"thread"`` (the parts share this interpreter; the step between physics calls is a
  numba kernel that releases the GIL, so only a few microseconds of Python per step hold it) or
  ``"process"`` (one worker process per part, each with its own interpreter, kept for the
  process's later batches). Which to use where: docs/performance.md, "Threads or processes".
- ``kernel``: ``"compiled"`` (the numba kernel generated from the controller's source,
  :mod:`quadgait.engines.kernels`) or ``"numpy"`` (the same function in NumPy, the reference).
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
from collections.abc import Iterator

from quadgait._choices import KERNELS, WORKER_KINDS
from quadgait.errors import ConfigError

__all__ = ["Execution", "WORKER_KINDS", "KERNELS", "current", "using"]


@dataclasses.dataclass(frozen=True)
class Execution:
    """How a MuJoCo C batch is split and stepped (see the module); numbers do not depend on it."""

    workers: int | None = None
    kind: str = "thread"
    kernel: str = "compiled"

    def __post_init__(self) -> None:
        if self.workers is not None and (not isinstance(self.workers, int) or self.workers < 1):
            raise ConfigError(f"workers must be a positive integer, got {self.workers!r}")
        if self.kind not in WORKER_KINDS:
            raise ConfigError(f"worker kind must be one of {', '.join(WORKER_KINDS)}, got {self.kind!r}")
        if self.kernel not in KERNELS:
            raise ConfigError(f"kernel must be one of {', '.join(KERNELS)}, got {self.kernel!r}")


_CURRENT: contextvars.ContextVar[Execution] = contextvars.ContextVar("quadgait_execution", default=Execution())


def current() -> Execution:
    """The execution setting in force (:func:`using`; by default all cores, threads, the compiled kernel)."""
    return _CURRENT.get()


@contextlib.contextmanager
def using(execution: Execution) -> Iterator[Execution]:
    """Run the enclosed batches with ``execution``: ``with using(Execution(workers=4, kind="process")): ...``."""
    token = _CURRENT.set(execution)
    try:
        yield execution
    finally:
        _CURRENT.reset(token)
