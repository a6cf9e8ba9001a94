"""Does the compiled step (or a worker process) change any result? (issue 23): the reference sweep three ways.

The reference sweep of ``experiments/reference_check.py`` (speed command 0.3-1.8 m/s x k2 {0, 0.04,
0.08} x ``--replicates`` CPG starts, 8 s, the last 4 s analysed) on the MuJoCo C engine: with the step
between physics calls in NumPy on 2 threads (the reference), as the numba kernel generated from it on
2 threads, and as that kernel in 2 worker processes. Each is compared set by set with the reference:
equal gait names, speeds within 2 %, and whether every recorded array is bit-identical.
Writes docs/kernel_check.json.

Usage: python experiments/kernel_check.py [--replicates N] [--out JSON]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from reference_check import DURATION, WINDOW, compare, reference_sets  # noqa: E402

from quadgait import body as body_mod  # noqa: E402
from quadgait.analysis.summary import to_frame  # noqa: E402
from quadgait.engines.simulate import SimConfig, simulate  # noqa: E402
from quadgait.execution import Execution, using  # noqa: E402

RUNS = {
    "numpy, 2 threads": Execution(workers=2, kernel="numpy"),
    "compiled, 2 threads": Execution(workers=2, kernel="compiled"),
    "compiled, 2 worker processes": Execution(workers=2, kind="process", kernel="compiled"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=16, help="CPG starts per cell (16: 480 sets)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "docs" / "kernel_check.json")
    args = ap.parse_args()
    sets, params, seeds = reference_sets(args.replicates)
    body = body_mod.default_body()
    config = SimConfig(duration=DURATION, record_window=WINDOW, engine="mujoco")
    rollouts, frames, walls = {}, {}, {}
    for name, execution in RUNS.items():
        with using(execution):
            t0 = time.perf_counter()
            rollouts[name] = simulate(params, seeds=seeds, body=body, config=config)
            walls[name] = time.perf_counter() - t0
        frames[name] = to_frame(rollouts[name], body)
        for column in ("speed_command", "load_feedback_gain"):  # the cells compare() groups by
            frames[name][column] = sets[column].to_numpy()
        print(f"{name}: {len(seeds)} sets in {walls[name]:.1f} s", file=sys.stderr, flush=True)
    ref_name = next(iter(RUNS))
    ref = rollouts[ref_name]
    out = {"sets": int(len(seeds)), "duration_s": DURATION, "window_s": WINDOW, "reference": ref_name,
           "gaits": frames[ref_name].gait.value_counts().to_dict(), "runs": {}}
    for name, r in rollouts.items():
        identical = all(np.array_equal(a, b, equal_nan=True) for a, b in zip(r.recording, ref.recording)) and \
            np.array_equal(r.work, ref.work) and np.array_equal(r.fell_time, ref.fell_time, equal_nan=True)
        out["runs"][name] = {"wall_s": round(walls[name], 2), "bit_identical": bool(identical),
                             **compare(frames[name], frames[ref_name])}
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
