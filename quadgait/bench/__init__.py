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

Modules: :mod:`.settings` (sizes and goals), :mod:`.loops` (what is timed), :mod:`.child` (the
subprocesses, the machine), :mod:`.report` (the run and its report). It uses quadgait's public
names only.
"""

from quadgait.bench.loops import (
    NumpyController,
    bench_config,
    python_loop,
    replay_controls,
)
from quadgait.bench.report import format_report, main, run_benchmark
from quadgait.bench.settings import (
    DEFAULT_BATCHES,
    DEFAULT_STEPS,
    GOALS,
    REFERENCE_BATCH,
)

__all__ = [
    "DEFAULT_BATCHES",
    "DEFAULT_STEPS",
    "GOALS",
    "REFERENCE_BATCH",
    "NumpyController",
    "bench_config",
    "format_report",
    "main",
    "python_loop",
    "replay_controls",
    "run_benchmark",
]
