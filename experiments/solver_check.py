"""Solver iterations vs gait results and throughput (issue 7): Newton 4/8 (the model) against 1/4 and 2/4.

A reference set (speed 0.3-1.65 x k2 {0, 0.08} x 3 starts, 6 s) run once per setting in one process;
prints env-steps/s and, against 4/8, the share of equal gait names and the relative speed change.
Usage: python experiments/solver_check.py
"""
import numpy as np
from quadgait.cache import enable_compilation_cache; enable_compilation_cache()
from quadgait.analysis.summary import to_frame
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.workflows import sweep as sw

spec = sw.SweepSpec(axes=(sw.parse_axis("speed=0.3:1.65:10"), sw.parse_axis("k2=0,0.08")), replicates=3, duration=6, window=3, seed=5)
sets = sw.design(spec); body = spec.body()
spec = spec.resolved()
params, seeds, target = sw._chunk_inputs(sw.SweepSpec(**{**spec.__dict__, "chunk": len(sets)}), sets, body)
out = {}
for it, ls in ((4, 8), (1, 4), (2, 4)):
    cfg = SimConfig(duration=6, record_window=3, solver_iterations=it, ls_iterations=ls)
    simulate(params, seeds=seeds, config=cfg)  # compile
    r = simulate(params, seeds=seeds, config=cfg)
    t = to_frame(r, body)
    out[(it, ls)] = t
    print(it, ls, f"{r.env_steps / r.wall_time:,.0f} env-steps/s", flush=True)
ref = out[(4, 8)]
for k, t in out.items():
    same = (t.gait == ref.gait).mean()
    ok = ~(ref.fell | t.fell)
    dv = np.abs(t.speed_mps[ok] - ref.speed_mps[ok]) / ref.speed_mps[ok]
    print(k, f"gait same {same:.2%}, speed rel diff median {np.median(dv):.2%} max {dv.max():.2%}, falls {int(t.fell.sum())} vs {int(ref.fell.sum())}")
