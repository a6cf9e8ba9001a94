"""Which parameters decide where the bundled body's transitions fall along a speed ramp (issue 26.3).

A Morris screen (``quadgait sensitivity --method morris --ramp-speed``): every design point one speed
ramp 0.3 -> 1.9 -> 0.3 m/s along the bundled schedule (40 s each way, 5 s holds, MuJoCo C, one random
CPG start), the outputs the commands where walk -> trot and trot -> canter settle going up, and where the
walk ends going up (walk-end: also when a band of footfall canters follows it). A ramp without the
change counts as the end of the range it did not reach (the walk's: 0.3 m/s; trot -> canter: 1.9 m/s,
it never cantered), and the script says how many did so. Also the uncensored outputs ``up-share:walk``,
``up-share:trot`` and ``up-share:canter``: the share of each ramp's up-going windows in that family.

Writes ``docs/sensitivity/transitions.csv`` and ``docs/sensitivity/transitions.png`` and prints the
tables; the same as ``quadgait sensitivity`` with the settings below (docs/sensitivity.md).

``--replicates N``: every design point runs from N CPG starts and its output is their mean (the
start's own effect, a lead or a flicker band, averages out of the elementary effects); the files
then end in ``_rN``.

Usage: python experiments/sensitivity_transitions.py [--out runs/sens_ramp] [--samples 8]
       python experiments/sensitivity_transitions.py --narrow --samples 20 --chunk 110 --out runs/sens_narrow
       python experiments/sensitivity_transitions.py --narrow --samples 20 --replicates 3 --chunk 132 --out runs/sens_narrow_r3
       (another --samples than 20 narrow, 8 wide: the files end in _sN too)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from quadgait.workflows import ramp as rp
from quadgait.workflows import sensitivity as sa
from quadgait.workflows import sweep as sw

DOCS = Path(__file__).resolve().parents[1] / "docs" / "sensitivity"
VARY = ("k2=0.12:0.34", "k1=2:4", "T_a=0.4:0.8", "b=2.5:3.5", "trunk_mass=0.6:1.2", "shank_mass=0.22:0.42",
        "hip_x=0.16:0.22", "thigh_length=0.075:0.105", "contact_timeconst=0.03:0.055", "pitch_inertia_ratio=0.7:1.5")
# --narrow: about +/-10 % around the bundled body and Table 1, so that more ramps make both changes
NARROW = ("k2=0.2:0.26", "k1=2.7:3.3", "T_a=0.54:0.66", "b=2.7:3.3", "trunk_mass=0.78:0.95", "shank_mass=0.29:0.35",
          "hip_x=0.172:0.21", "thigh_length=0.081:0.099", "contact_timeconst=0.039:0.048",
          "pitch_inertia_ratio=0.99:1.21")
LOW, HIGH, RAMP_TIME, HOLD = 0.3, 1.9, 40.0, 5.0
MISSING = {"transition:walk-trot": LOW, "transition:walk-end": LOW, "transition:trot-canter": HIGH}
# Uncensored outputs: the share of each ramp's up-going windows in a family (defined for every ramp).
SHARES = ("up-share:walk", "up-share:trot", "up-share:canter")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/sens_ramp")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--narrow", action="store_true", help="The ranges of NARROW (about +/-10 %%).")
    ap.add_argument("--chunk", type=int, default=None, help="Ramps per chunk [the ramps' default, 8].")
    ap.add_argument("--replicates", type=int, default=1, help="CPG starts per design point (its output: their mean).")
    args = ap.parse_args()
    spec = rp.ramp_spec(rp.RampSettings(speed_low=LOW, speed_high=HIGH, ramp_time=RAMP_TIME, hold=HOLD),
                        axes=tuple(sw.parse_axis(t) for t in (NARROW if args.narrow else VARY)), sampling="morris",
                        samples=args.samples, replicates=args.replicates, engine="mujoco", chunk=args.chunk)
    report, windows, transitions = rp.run_ramp(spec, args.out)
    print(f"{sw.n_sets(spec)} ramps ({args.replicates} per design point) of {spec.duration:g} s ({report.sets_run} run now, {report.chunks_skipped} chunks resumed)")
    ids = sorted(windows["set_id"].unique())
    fell = int(windows.groupby("set_id")["leg_reached"].first().ne("complete").sum())
    frames, rows = [], []
    for output, missing in MISSING.items():
        values = sa.transition_values(transitions, ids, output)
        print(f"{output}: {int(np.isnan(values).sum())} of {len(values)} ramps without it (counted as {missing:g} m/s); "
              f"median of the others {np.nanmedian(values):.2f} m/s; {fell} ramps fell")
        frame = sa.analyze(windows, spec, output, missing=missing, transitions=transitions)
        print(frame.round(3).to_string())
        frames.append(frame)
        rows.append(frame.reset_index().assign(output=output, missing_value=missing,
                                               without=int(np.isnan(values).sum()), ramps=len(values), fell=fell))
    for output in SHARES:
        values = sa.share_values(windows, ids, output)
        print(f"{output}: mean {np.nanmean(values):.3f} over {len(values)} ramps")
        frame = sa.analyze(windows, spec, output, transitions=transitions)
        print(frame.round(3).to_string())
        frames.append(frame)
        rows.append(frame.reset_index().assign(output=output, missing_value=np.nan, without=0, ramps=len(values),
                                               fell=fell))
    DOCS.mkdir(parents=True, exist_ok=True)
    name = ("transitions_narrow" if args.narrow else "transitions") + (f"_r{args.replicates}" if args.replicates > 1 else "")
    if args.samples != (20 if args.narrow else 8):  # the documented screens' trajectories keep the short names
        name += f"_s{args.samples}"
    pd.concat(rows, ignore_index=True).to_csv(DOCS / f"{name}.csv", index=False, float_format="%.4g")
    sa.bar_chart(frames, DOCS / f"{name}.png")
    print(f"wrote {DOCS / (name + '.csv')} and {DOCS / (name + '.png')}")


if __name__ == "__main__":
    main()
