"""Does Table 1, unchanged, trot at 1.1 m/s +/- 10 % for 20 s on the bundled body, from several starts?

Runs Table 1 for --duration seconds (default 20, last half analysed) from --starts random
CPG starts plus the trot start, and writes a small table (docs/calibration.csv) and prints
it. Usage: python experiments/calibration_check.py [--duration 20] [--starts 6]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from quadgait.analysis.summary import to_frame
from quadgait.body import default_body
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.model import params as P


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--starts", type=int, default=6)
    ap.add_argument("--out", default="docs/calibration.csv")
    args = ap.parse_args()
    body = default_body()
    rows = []
    for start, seeds in (("random", np.arange(args.starts)), ("trot", np.array([0]))):
        cfg = SimConfig(duration=args.duration, record_window=args.duration / 2, start=start)
        r = simulate(P.TABLE1, seeds=seeds, config=cfg)
        t = to_frame(r, body)
        t.insert(0, "start", start)
        rows.append(t)
    import pandas as pd

    table = pd.concat(rows, ignore_index=True)
    cols = ["start", "seed", "gait", "speed_mps", "froude", "stride_period", "duty_LF", "duty_LH", "duty_RF",
            "duty_RH", "phase_LH", "phase_RF", "phase_RH", "phase_spread", "n_strides", "fell"]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table[cols].to_csv(args.out, index=False, float_format="%.4g")
    print(table[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    ok = (~table.fell) & table.speed_mps.between(0.99, 1.21) & (table.gait == "trot")
    print(f"{int(ok.sum())} of {len(table)} runs trot at 1.1 m/s +/- 10 % over {args.duration:g} s "
          f"(body {body.total_mass:.2f} kg, leg {body.leg_length:.2f} m)")


if __name__ == "__main__":
    main()
