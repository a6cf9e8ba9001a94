"""Where the engines disagree on the reference sweep, which is right? A smaller time step in C decides.

Reads the per-set table of ``engine_check.py`` (``--table``), takes the sets whose footfall
gait differs between ``mjx`` and ``mujoco``, and reruns them in MuJoCo C at dt 0.25 ms with
both CPG integrators (and at 0.5 ms), printing each set's gait under every run.

Usage: python experiments/engine_disagreements.py docs/engine_check_480_euler_sets.csv --replicates 16 --integrator euler
(``--replicates`` and ``--integrator`` as the table was made.)
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import pandas as pd
from engine_check import DURATION, WINDOW, reference_sets

from quadgait import body as body_mod
from quadgait.analysis.summary import summarize
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.model.params import take


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table")
    ap.add_argument("--replicates", type=int, default=16)
    ap.add_argument("--integrator", default="euler", help="the CPG integrator the table's mjx/mujoco runs used")
    args = ap.parse_args()
    table = pd.read_csv(args.table)
    idx = np.nonzero((table.mjx_gait != table.mujoco_gait).to_numpy())[0]
    _, params, seeds = reference_sets(args.replicates)
    p, s = take(params, idx), seeds[idx]
    body = body_mod.default_body()
    runs = {"mujoco dt 0.5 ms": {"dt": 0.0005, "cpg_integrator": args.integrator},
            "mujoco dt 0.25 ms": {"dt": 0.00025, "cpg_integrator": args.integrator},
            "mujoco dt 0.25 ms, exponential": {"dt": 0.00025, "cpg_integrator": "exponential"}}
    out = {name: summarize(simulate(p, seeds=s, body=body, config=SimConfig(
        duration=DURATION, record_window=WINDOW, engine="mujoco", **kw)), body) for name, kw in runs.items()}
    for k, i in enumerate(idx):
        row = {"set": int(i), "cell": table.cell[i], "mjx": table.mjx_gait[i], "mujoco": table.mujoco_gait[i],
               "mjx other shape": table.mjx_split_gait[i] if "mjx_split_gait" in table else None}
        row.update({name: f"{r[k]['gait']} {r[k]['speed_mps']:.3f}" for name, r in out.items()})
        print(json.dumps(row))


if __name__ == "__main__":
    main()
