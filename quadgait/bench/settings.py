"""The benchmark's sizes and the project's throughput goals (docs/performance.md states and tracks each goal)."""

from __future__ import annotations

from quadgait import _choices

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
    "scaling_parts": (4, 8),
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
    # issue 23: the MuJoCo C engine in worker processes, and what the measured shares predict for many cores
    "workers_over_rollout_replay": (">=", 0.9, " (2 workers)", "mujoco"),
    "predicted_over_physics_16_cores": (">=", 0.8, " (model)", "mujoco"),
    "predicted_over_physics_64_cores": (">=", 0.8, " (model)", "mujoco"),
}
GOALS = {name: f"{op} {limit}{note}" for name, (op, limit, note, _) in GOAL_LIMITS.items()}
SCALING_PARTS = (16, 32, 64, 128, 256, 512, 1024)  # sets per part whose time shares are measured (one thread)
SCALING_CORES = (1, 2, 4, 8, 16, 32, 64)  # cores the model predicts for, at REFERENCE_BATCH (parts of 1024 / N)
REPLAY_ROUNDS = 4  # open-loop replay and the MuJoCo closed loop timed in alternation, best of each
ENGINES = _choices.ENGINES  # the closed loops it can time
K2_SPREAD = (0.07, 0.09)  # k2 (Table 1: 0.08) drawn uniformly, so that the sets differ
CHILD_TIMEOUT_S = 300


