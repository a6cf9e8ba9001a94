"""Gait transitions on speed ramps and their hysteresis (issue 14): docs/ramps.md and its figures.

1. The bundled body and schedule: ramps 0.3 -> 1.2 -> 0.3 m/s, k2 in K2, ramp times in
   RAMP_TIMES (each way; 5 s holds), REPLICATES random CPG starts each: the walk <-> trot
   transition speeds going up and coming down, and the hysteresis width.
2. The same speeds at constant command (12 s, last 8 s analysed, REPLICATES starts): where
   the constant-speed map changes from walk to trot, beside the ramps.
3. The gallop body on its own schedule (speed_schedule_gallop.toml): one ramp 0.33 -> 1.57 -> 0.33 m/s
   at k2 = 0.08, REPLICATES starts: walk <-> trot and trot <-> canter/gallop.

Every run uses the MuJoCo C engine. Writes docs/ramp_hysteresis.png, docs/ramp_ribbons.png,
docs/ramp_ribbons_gallop.png and docs/ramp_hysteresis.csv, and prints the numbers.

Usage: python experiments/hysteresis.py [--work runs/hysteresis] [--replicates 4]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from quadgait.analysis import windows as win
from quadgait.viz.plot import ramp_ribbons
from quadgait.workflows import ramp as rp
from quadgait.workflows import sweep as sw

ROOT = Path(__file__).resolve().parent.parent
K2 = (0.04, 0.08, 0.12, 0.16)
RAMP_TIMES = (20.0, 40.0, 80.0)
LOW, HIGH, HOLD = 0.3, 1.2, 5.0


def ramps(work: Path, replicates: int) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Windows, transitions and hysteresis of every ramp time (one ramp sweep each)."""
    all_w, all_t = [], []
    for ramp_time in RAMP_TIMES:
        spec = rp.ramp_spec(rp.RampSettings(speed_low=LOW, speed_high=HIGH, ramp_time=ramp_time, hold=HOLD),
                            axes=(sw.parse_axis("k2=" + ",".join(str(k) for k in K2)),), replicates=replicates,
                            seed=14, engine="mujoco")
        t0 = time.perf_counter()
        _, w, t = rp.run_ramp(spec, work / f"ramp_{ramp_time:g}")
        print(f"ramp time {ramp_time:g} s: {spec.duration:g} s runs x {len(w['set_id'].unique())}, "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
        all_w.append(w.assign(ramp_time=ramp_time))
        all_t.append(t.assign(ramp_time=ramp_time))
    windows, transitions = pd.concat(all_w, ignore_index=True), pd.concat(all_t, ignore_index=True)
    # set_id restarts in every sweep: (ramp_time, set_id) names a ramp.
    h = pd.concat([rp.hysteresis(t).assign(ramp_time=rt) for rt, t in transitions.groupby("ramp_time")],
                  ignore_index=True)
    return windows, transitions, h


def constant_map(work: Path, replicates: int) -> pd.DataFrame:
    spec = sw.validate_spec(sw.SweepSpec(
        axes=(sw.parse_axis(f"speed={LOW}:{HIGH}:19"), sw.parse_axis("k2=" + ",".join(str(k) for k in K2))),
        replicates=replicates, seed=14, duration=12.0, window=8.0, engine="mujoco"))
    t0 = time.perf_counter()
    sw.run_sweep(spec, work / "constant")
    print(f"constant-speed map: {sw.n_sets(spec)} sets, {time.perf_counter() - t0:.0f} s", flush=True)
    return sw.read_sweep(work / "constant")


def walk_trot_boundary(table: pd.DataFrame) -> pd.DataFrame:
    """Per k2: the lowest command from which trots are the majority at every faster command."""
    rows = []
    for k2, g in table.groupby("load_feedback_gain"):
        share = g.assign(trot=g["gait"] == "trot").groupby("speed_command")["trot"].mean()
        speeds = share.index.to_numpy()
        ok = share.to_numpy() > 0.5
        above = [s for i, s in enumerate(speeds) if ok[i:].all()]
        rows.append({"load_feedback_gain": k2, "constant_trot_from": min(above) if above else np.nan,
                     "constant_walk_below": speeds[~ok].max() if (~ok).any() else np.nan})
    return pd.DataFrame(rows)


def figure(h: pd.DataFrame, boundary: pd.DataFrame, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.add_subplot()
    walk_trot = h[(h["from"] == "walk") & (h["to"] == "trot")]
    colours = dict(zip(RAMP_TIMES, ("#1f77b4", "#2ca02c", "#d62728")))
    offsets = dict(zip(RAMP_TIMES, (-0.006, 0.0, 0.006)))
    for rt, g in walk_trot.groupby("ramp_time"):
        x = g["load_feedback_gain"] + offsets[rt]
        rate = (HIGH - LOW) / rt
        ax.plot(x, g["up_command"], "^", color=colours[rt], ms=5, label=f"up, ramp {rt:g} s ({rate:.3f} m/s^2)")
        ax.plot(x, g["down_command"], "v", color=colours[rt], ms=5, mfc="none", label=f"down, ramp {rt:g} s")
    ax.plot(boundary["load_feedback_gain"], boundary["constant_trot_from"], "ks-", ms=6, lw=1,
            label="constant speed: trots from")
    ax.set_xlabel("k2, load feedback gain (1/N)")
    ax.set_ylabel("speed command at the walk <-> trot change (m/s)")
    ax.set_title("walk -> trot going up, trot -> walk coming down (bundled body, MuJoCo C)", fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="runs/hysteresis")
    ap.add_argument("--replicates", type=int, default=4)
    args = ap.parse_args()
    work = Path(args.work)
    docs = ROOT / "docs"
    windows, transitions, h = ramps(work, args.replicates)
    table = constant_map(work, args.replicates)
    boundary = walk_trot_boundary(table)
    h.to_csv(docs / "ramp_hysteresis.csv", index=False)
    figure(h, boundary, docs / "ramp_hysteresis.png")
    example = windows[(windows["ramp_time"] == 40.0) & (windows["replicate"] == 0)]
    ramp_ribbons(example, transitions[(transitions["ramp_time"] == 40.0) & (transitions["replicate"] == 0)],
                 path=docs / "ramp_ribbons.png")
    walk_trot = h[(h["from"] == "walk") & (h["to"] == "trot")]
    summary = walk_trot.groupby(["ramp_time", "load_feedback_gain"]).agg(
        n=("width", "size"), up=("up_command", "mean"), down=("down_command", "mean"), width=("width", "mean"),
        width_sd=("width", "std"))
    n_ramps = windows.groupby(["ramp_time", "set_id"]).ngroups
    fell = windows.groupby(["ramp_time", "set_id"])["leg_reached"].first().ne("complete").sum()
    print(f"{n_ramps} ramps, {fell} fell; walk<->trot pairs found in {len(walk_trot)}")
    print(summary.round(3).to_string())
    print(boundary.round(3).to_string(index=False))
    other = transitions[~transitions["from"].isin(["walk", "trot"]) | ~transitions["to"].isin(["walk", "trot"])]
    print("other transitions:", other.groupby(["direction", "from", "to"]).size().to_dict())

    # The gallop body on its own schedule: walk, trot and the fast gaits on one ramp.
    spec = rp.ramp_spec(rp.RampSettings(speed_low=0.33, speed_high=1.57, ramp_time=40.0, hold=HOLD),
                        overrides=(("load_feedback_gain", 0.08),), replicates=args.replicates, seed=14,
                        engine="mujoco", schedule="speed_schedule_gallop.toml")
    _, w, t = rp.run_ramp(spec, work / "gallop")
    ramp_ribbons(w, t, path=docs / "ramp_ribbons_gallop.png")
    print("gallop body transitions:")
    columns = ["set_id", "direction", "from", "to", "time", "speed_command", "speed_mps"]
    print(t[columns].round(3).to_string(index=False))
    for line in rp.hysteresis_lines(t):
        print(line)
    fams = w.assign(family=[win.family(g) for g in w["gait"]]).groupby(["direction", "family"]).size()
    print("gallop body windows by family:", fams.to_dict())


if __name__ == "__main__":
    main()
