"""Named choices of the simulation, the analysis and the sweeps: one source, light to import.

This module imports nothing (no JAX, no MuJoCo, no NumPy), so that the command line
(:mod:`quadgait.cli`) builds its options' choices from it and ``quadgait --help`` answers
without starting JAX. The library modules take their constants from here:
:mod:`quadgait.engines.simulate` (``LOAD_SIGNALS``, ``CPG_STARTS``, ``ENGINES``), :mod:`quadgait.model.cpg`
(``SWING_RULES``), :mod:`quadgait.analysis.gait` (``GAIT_SOURCES``) and :mod:`quadgait.workflows.sweep`
(``SAMPLINGS``); ``LEGS``, the leg order of every array, is :mod:`quadgait.body`'s,
:mod:`quadgait.analysis.gait`'s, :mod:`quadgait.engines.mujoco_c`'s and the command line's.

``SEARCH_METHODS``, ``SEARCH_AGGREGATES`` and ``CAMERA_NAMES`` are the command line's
spellings of :data:`quadgait.workflows.search.METHODS`, the aggregates :class:`quadgait.workflows.search.SearchSpec`
accepts and the keys of :data:`quadgait.viz.render.CAMERAS`; those modules keep their own
(tests/test_cli_light.py keeps them equal).
"""

from __future__ import annotations

__all__ = [
    "CAMERA_NAMES",
    "CPG_STARTS",
    "ENGINES",
    "KERNELS",
    "WORKER_KINDS",
    "GAIT_SOURCES",
    "LEGS",
    "LOAD_SIGNALS",
    "SAMPLINGS",
    "SEARCH_AGGREGATES",
    "SEARCH_METHODS",
    "SWING_RULES",
    "SWING_RULE",
    "CPG_START",
    "CPG_INTEGRATORS",
    "CPG_INTEGRATOR",
]

LEGS = ("LF", "LH", "RF", "RH")  # seed section 1: legs 1-4 (docs/model.md, reading 1)
# The leg load fed back to the flexor (SimConfig.load_signal).
LOAD_SIGNALS = {
    "foot_normal": "normal ground reaction force on each foot (N), 0 in the air (docs/model.md, reading 5)",
    "knee_axial": "compressive axial force of each linear joint's actuator, max(F_i, 0) (N)",
}
# CPG start states (SimConfig.start).
CPG_STARTS = ("random", "trot")
# Physics engines (SimConfig.engine).
ENGINES = {
    "mjx": "MuJoCo MJX (JAX, float32): CPG, PD and physics fused in one jitted, vmapped function",
    "mujoco": "MuJoCo C (float64): all sets stepped in parallel parts, the controller compiled between steps",
}
# Swing/stance rules (SimConfig.swing_rule): docs/model.md, reading 3, and its alternative.
SWING_RULES = ("flexor_over_extensor", "flexor_active")
SWING_RULE = "flexor_over_extensor"  # the default: docs/model.md, reading 3
CPG_START = "random"  # the default CPG start (SimConfig.start, model.cpg.initial_state)
# How the network is advanced over one control step (SimConfig.cpg_integrator, model.cpg.integrate).
CPG_INTEGRATORS = {
    "euler": "explicit Euler, x += h dx/dt",
    "exponential": "exponential Euler: the linear leaks -u/T_r, -v/T_a integrated exactly over h, inputs held",
}
# The default integrator: nearer a fine run than explicit Euler at the same cost (docs/engines.md).
CPG_INTEGRATOR = "exponential"
# Which gait a table's reader (a plot, an objective) takes: the footfalls' or the CPG's.
GAIT_SOURCES = ("footfall", "cpg")
# How a sweep picks its sets (SweepSpec.sampling).
SAMPLINGS = ("grid", "random", "lhs", "sobol", "morris")
# Command-line spellings of constants kept in heavy modules (equal by a test, see above).
SEARCH_METHODS = ("cma", "openai-es")  # = quadgait.workflows.search.METHODS
SEARCH_AGGREGATES = ("worst", "mean")  # SearchSpec.aggregate
CAMERA_NAMES = ("track", "side", "back")  # = tuple(quadgait.viz.render.CAMERAS)

# How a MuJoCo C batch runs (quadgait.execution): parts in threads of this process or in worker processes,
# and the step between physics calls as the numba kernel generated from the controller or in NumPy.
WORKER_KINDS = ("thread", "process")
KERNELS = ("compiled", "numpy")
