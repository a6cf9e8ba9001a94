"""Probe: is there a middle knot for the gallop body's schedule that trots at k2 = 0.08 and at k2 = 0?

64 Latin-hypercube candidates, every speed parameter between the bundled 0.3 m/s knot and Table 1,
each run at k2 = 0.08 and 0 from 2 starts (MuJoCo C, 12 s, last 8 s): prints the gait counts and the
candidates that trot most often (docs/gallery.md, the speed schedule of the gallop body).

Usage: python experiments/gallop_middle_probe.py
"""
import time

import numpy as np
import pandas as pd
from scipy.stats import qmc

from quadgait import body as B
from quadgait.analysis.summary import analyze_rollout
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.inputs.paramfile import read_params
from quadgait.inputs.schedule import SPEED_PARAMETERS, default_schedule
from quadgait.model import params as P

slow = {n: float(v) for n, v in default_schedule().params_at(0.3).items()}
t1 = {n: float(getattr(P.TABLE1, n)) for n in SPEED_PARAMETERS}
_, body = read_params("gaits/trot.toml")
N = 64
u = qmc.LatinHypercube(d=7, seed=7).random(N)
cand = pd.DataFrame({n: slow[n] + u[:, j] * (t1[n] - slow[n]) for j, n in enumerate(SPEED_PARAMETERS)})
rows = []
for k2 in (0.08, 0.0):
    for seed in (21, 22):
        rows.append(cand.assign(load_feedback_gain=k2, seed=seed, cand=np.arange(N)))
sets = pd.concat(rows, ignore_index=True)
n = len(sets)
varied = [*SPEED_PARAMETERS, "load_feedback_gain"]
params = P.with_overrides(P.broadcast(P.TABLE1, n), {c: sets[c].to_numpy() for c in varied})
t0 = time.time()
r = simulate(params, seeds=sets["seed"].to_numpy().astype(np.uint32), body=B.variants([body] * n, B.default_body()),
             config=SimConfig(duration=12.0, record_window=8.0, engine="mujoco"))
a = analyze_rollout(r, B.default_body())
sets["gait"], sets["speed"], sets["spread"] = a.gait, a.speed, a.phase_spread
print(f"{n} runs in {time.time()-t0:.0f} s")
g = sets.groupby("cand").agg(trots=("gait", lambda s: int((s == "trot").sum())), vmin=("speed", "min"),
                             vmax=("speed", "max"), spread=("spread", "max"))
print("candidates by trotting runs (of 4):", g.trots.value_counts().to_dict())
print(sets.groupby(["load_feedback_gain"]).gait.value_counts())
ok = g[(g.trots == g.trots.max())].copy()
ok["dist"] = (0.5 * (ok.vmin + ok.vmax) - 0.8).abs()
print(ok.sort_values("dist").head(8))
best = int(ok.sort_values("dist").index[0]) if len(ok) else None
if best is not None:
    print({n: float(cand.loc[best, n]) for n in SPEED_PARAMETERS})
