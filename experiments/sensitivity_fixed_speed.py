"""Which of the seven speed parameters (with k1 and k2) decide the gait at the transition speeds (issue 26.3).

A ramp follows the schedule, so its speed parameters cannot vary; here they do. At each of two speed
commands of the bundled schedule where constant-command runs from random starts mix the two gaits of
a change (0.8 m/s: walk or trot; 1.6 m/s: trot or canter; on the ramps the changes settle higher, at
about 0.88 and 1.76 m/s, by hysteresis: docs/sensitivity.md), a Morris screen varies the schedule's
seven values there (``quadgait.inputs.schedule.SPEED_PARAMETERS``) and k1, k2 by +/-10 % around the
schedule's values,
every point run from ``--replicates`` random CPG starts (8 s, the last 4 s analysed, MuJoCo C). The
output is the share of a point's starts in the slower family (walk at the low command, trot at the high
one): which parameters tip the gait at that speed from one side of the transition to the other.

Writes ``docs/sensitivity/fixed_speed.csv`` and ``docs/sensitivity/fixed_speed.png``.

Usage: python experiments/sensitivity_fixed_speed.py [--samples 20] [--replicates 4] [--out runs/sens_fixed]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from quadgait.inputs.schedule import SPEED_PARAMETERS, default_schedule
from quadgait.model.params import PARAMETER_INFO, TABLE1, to_dict
from quadgait.workflows import sensitivity as sa
from quadgait.workflows import sweep as sw

DOCS = Path(__file__).resolve().parents[1] / "docs" / "sensitivity"
POINTS = {0.8: "family:walk", 1.6: "family:trot"}  # command (m/s) -> output: where constant runs mix the two gaits
SPAN = 0.10  # +/- 10 % of each value


def spec_at(command: float, samples: int, replicates: int, chunk: int) -> sw.SweepSpec:
    schedule = default_schedule()
    values = {**to_dict(TABLE1), **dict(schedule.params), **schedule.params_at(command)}  # the schedule's set there
    names = [*SPEED_PARAMETERS, "hip_feedback_gain", "load_feedback_gain"]
    axes = []
    for name in names:
        v = float(values[name])
        lo, hi = sorted((v * (1 - SPAN), v * (1 + SPAN)))
        axes.append(sw.parse_axis(f"{name}={lo:.6g}:{hi:.6g}"))
    fixed = tuple(sorted((k, float(v)) for k, v in dict(schedule.params).items()
                         if k in PARAMETER_INFO and k not in names))
    return sw.SweepSpec(axes=tuple(axes), sampling="morris", samples=samples, replicates=replicates, duration=8.0,
                        window=4.0, engine="mujoco", overrides=fixed, chunk=chunk)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/sens_fixed")
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--replicates", type=int, default=4)
    ap.add_argument("--chunk", type=int, default=440)
    args = ap.parse_args()
    frames, rows = [], []
    for command, output in POINTS.items():
        spec = spec_at(command, args.samples, args.replicates, args.chunk)
        out = Path(args.out) / f"v{command:g}"
        report = sw.run_sweep(spec, out)
        table = sw.read_sweep(out)
        print(f"{command:g} m/s: {sw.n_sets(spec)} sets ({report.sets_run} run now, {report.wall_s:.0f} s); "
              f"gaits {table['gait'].value_counts().to_dict()}")
        frame = sa.analyze(table, spec, output)
        frame.attrs["output"] = f"{output} at {command:g} m/s"
        print(frame.round(3).to_string())
        frames.append(frame)
        rows.append(frame.reset_index().assign(command=command, output=output, sets=len(table),
                                               share=float(sa.output_values(table, output, 1).mean())))
    DOCS.mkdir(parents=True, exist_ok=True)
    pd.concat(rows, ignore_index=True).to_csv(DOCS / "fixed_speed.csv", index=False, float_format="%.4g")
    sa.bar_chart(frames, DOCS / "fixed_speed.png")
    print(f"wrote {DOCS / 'fixed_speed.csv'} and {DOCS / 'fixed_speed.png'}")


if __name__ == "__main__":
    main()
