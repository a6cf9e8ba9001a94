"""Env-steps per second of the fused CPG-PD-MJX rollout at several batch sizes (issue 2's figures).

Usage: python experiments/bench_foundation.py [--duration 2.0] [--batches 1 256 1024]
Each batch size is one jitted call: first call (compile + run), then a second call (run
only). The compilation cache is off here so that the first call is a true compile.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from quadgait.engines.simulate import SimConfig, simulate
from quadgait.model import params as P


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 256, 1024])
    args = ap.parse_args()
    cfg = SimConfig(duration=args.duration, record_window=args.duration / 2)
    rng = np.random.default_rng(0)
    out = {}
    for b in args.batches:
        params = P.with_overrides(P.broadcast(P.TABLE1, b), {"k2": rng.uniform(0.0, 0.12, b)}).validate()
        seeds = np.arange(b)
        t0 = time.perf_counter()
        simulate(params, seeds=seeds, config=cfg)  # compile + run
        t1 = time.perf_counter()
        second = simulate(params, seeds=seeds, config=cfg)
        out[b] = {
            "first_call_s": round(t1 - t0, 2),
            "run_s": round(second.wall_time, 3),
            "env_steps_per_s": round(second.env_steps / second.wall_time),
            "fell": int(second.fell.sum()),
        }
        print(b, out[b], flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
