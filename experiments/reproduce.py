"""Reproduce the paper's claims with quadgait: gait vs speed with and without loading feedback.

One resumable sweep (``runs/reproduce``): the speed command of the bundled speed schedule
x the loading feedback gain k2, each combination from --replicates random CPG starts.
From it (figures in docs/, a results table in docs/reproduce_results.csv):

a. gait vs speed with the feedback (k2 = the schedule's own, 0.231 on the bundled body; the paper: walks slow, trot near 1.1 m/s, canters and
   transverse gallops fast);
b. the same with k2 = 0 (the hard-wired trot should persist);
c. the heatmap of gait over speed x k2;
d. the body tilt over each diagonal pair's support while trotting (k2 = 0: the CPGs'
   hard-wired trot) vs speed, and the 3 x 3 map of the two pairs' tilt types at a
   speed to the gait that emerges at that speed with feedback;
e. duty factor and stride frequency vs speed and Froude number, beside the animal
   trend (Alexander & Jayes 1983, J. Zool. 201:135-152: walk-trot near Froude 0.5,
   trot-gallop near 2-3; duty factor falls with speed).

Usage: python experiments/reproduce.py [--speeds 0.3:1.9:9] [--k2 K,K,...] [--replicates 3]
       [--duration 10] [--out runs/reproduce] [--docs docs] [--schedule FILE --k2-feedback K --engine mujoco|mjx]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from quadgait.body import default_body
from quadgait.viz import heatmap
from quadgait.viz.plot import GAIT_COLORS
from quadgait.workflows import sweep as sw

K2_PAPER = 0.08  # Table 1's k2: the feedback arm where the schedule names no k2 of its own
K2_BUNDLED = "0,0.04,0.08,0.12,0.16,0.2,0.23137413858955785,0.28,0.32"  # --k2: with the bundled schedule's own


def run(args) -> pd.DataFrame:
    spec = sw.SweepSpec(
        axes=(sw.parse_axis(f"speed={args.speeds}"), sw.parse_axis(f"k2={args.k2}")),
        replicates=args.replicates,
        duration=args.duration,
        window=args.duration / 2,
        seed=1,
        schedule=args.schedule,
        engine=args.engine,
    )
    report = sw.run_sweep(spec, args.out)
    print(f"sweep: {report.sets_run} sets run, {report.chunks_skipped} chunks resumed, {report.wall_s:.0f} s, "
          f"{report.sets_per_s:.2f} sets/s")
    return sw.read_sweep(args.out)


def _mode(s: pd.Series) -> str:
    return s.value_counts().idxmax()


def by_speed(table: pd.DataFrame, k2: float) -> pd.DataFrame:
    t = table[np.isclose(table["load_feedback_gain"], k2)].copy()
    t["gait_or_fell"] = np.where(t["fell"] | t["diverged"], "fell", t["gait"])
    ok = t[~(t["fell"] | t["diverged"])]
    g = t.groupby("speed_command")
    out = pd.DataFrame({
        "gait": g["gait_or_fell"].agg(_mode),
        "gaits": g["gait_or_fell"].agg(lambda s: ", ".join(f"{k} {v}" for k, v in s.value_counts().items())),
        "fell": g["fell"].sum(),
    })
    h = ok.groupby("speed_command")
    out["speed_mps"] = h["speed_mps"].mean()
    out["froude"] = h["froude"].mean()
    out["duty"] = h[["duty_LF", "duty_LH", "duty_RF", "duty_RH"]].mean().mean(axis=1)
    out["stride_hz"] = 1.0 / h["stride_period"].mean()
    return out


def fig_profiles(table: pd.DataFrame, docs: Path) -> None:
    for k2, name in ((K2_PAPER, "a_gait_vs_speed_feedback"), (0.0, "b_gait_vs_speed_k2_0")):
        sub = table[np.isclose(table["load_feedback_gain"], k2)]
        heatmap.profile(sub, "speed_command", path=docs / f"reproduce_{name}.png",
                        title=f"footfall gait and speed along the speed schedule, k2 = {k2:g}")


def fig_heatmap(table: pd.DataFrame, docs: Path) -> None:
    heatmap.heatmap(table, "speed_command", "k2", path=docs / "reproduce_c_heatmap_speed_k2.png",
                    title="footfall gait over speed command x loading feedback gain")


def tilt_analysis(table: pd.DataFrame, docs: Path) -> pd.DataFrame:
    """Tilt types of the hard-wired trot (k2 = 0) per speed, and the gait with feedback at that speed."""
    from quadgait.analysis.gait import TILT_THRESHOLD_RAD

    trot0 = table[np.isclose(table["load_feedback_gain"], 0.0) & (table["gait"] == "trot")].copy()
    for pair in ("LF_RH", "LH_RF"):  # the tilt types from the pitch changes, at the current threshold
        d = trot0[f"tilt_dpitch_{pair}"]
        trot0[f"tilt_{pair}"] = np.where(d > TILT_THRESHOLD_RAD, "up", np.where(d < -TILT_THRESHOLD_RAD, "down", "level"))
    fb = by_speed(table, K2_PAPER)
    rows = []
    for _, r in trot0.iterrows():
        rows.append({"speed_command": r["speed_command"], "tilt_LF_RH": r["tilt_LF_RH"],
                     "tilt_LH_RF": r["tilt_LH_RF"], "gait_with_feedback": fb.loc[r["speed_command"], "gait"]})
    tilts = pd.DataFrame(rows)
    fig = Figure(figsize=(11, 4), layout="constrained")
    ax = fig.add_subplot(1, 2, 1)
    if "tilt_dpitch_LF_RH" in trot0.columns:
        for pair, marker in (("LF_RH", "o"), ("LH_RF", "s")):
            ax.scatter(trot0["speed_command"], np.degrees(trot0[f"tilt_dpitch_{pair}"]), marker=marker,
                       label=pair.replace("_", "+"))
        for sign in (-1, 1):
            ax.axhline(sign * np.degrees(TILT_THRESHOLD_RAD), color="0.6", ls=":", lw=0.8)
        ax.text(ax.get_xlim()[0], np.degrees(TILT_THRESHOLD_RAD), " up", va="bottom", fontsize=7, color="0.4")
        ax.text(ax.get_xlim()[0], -np.degrees(TILT_THRESHOLD_RAD), " down", va="top", fontsize=7, color="0.4")
    ax.set_xlabel("speed command (m/s)")
    ax.set_ylabel("pitch change over the pair's double support (deg, nose up > 0)")
    ax.set_title("trunk tilt over each diagonal support, k2 = 0 trot")
    ax.legend(title="diagonal pair")
    ax2 = fig.add_subplot(1, 2, 2)
    combos = pd.crosstab([tilts["tilt_LF_RH"], tilts["tilt_LH_RF"]], tilts["gait_with_feedback"]) if len(tilts) else None
    ax2.axis("off")
    if combos is not None and len(combos):
        text = combos.to_string()
        ax2.text(0, 1, "tilt types (LF+RH, LH+RF) of the k2 = 0 trot at a speed\n-> gait at that speed with k2 = " + f"{K2_PAPER:g}"
                 "\n(counts over speeds x starts)\n\n" + text, family="monospace", va="top", fontsize=8)
    fig.savefig(docs / "reproduce_d_tilt.png", dpi=130)
    return tilts


def fig_duty_stride(fb: pd.DataFrame, nofb: pd.DataFrame, docs: Path) -> None:
    fig = Figure(figsize=(12, 4.5), layout="constrained")
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for data, label, style in ((fb, f"k2 = {K2_PAPER:g}", "-o"), (nofb, "k2 = 0", "--s")):
        ax1.plot(data["froude"], data["duty"], style, label=label, color="k" if label == f"k2 = {K2_PAPER:g}" else "0.5")
        for fr, duty, g in zip(data["froude"], data["duty"], data["gait"]):
            ax1.plot(fr, duty, "o", color=GAIT_COLORS.get(g, "k"), ms=6)
        ax2.plot(data["speed_mps"], data["stride_hz"], style, label=label, color="k" if label == f"k2 = {K2_PAPER:g}" else "0.5")
    for fr, text in ((0.5, "walk-trot\n(Fr 0.5)"), (2.5, "trot-gallop\n(Fr 2-3)")):
        ax1.axvline(fr, color="tab:red", lw=0.8, ls=":")
        ax1.text(fr, 0.9, text, color="tab:red", fontsize=7, ha="center")
    ax1.axvspan(2.0, 3.0, color="tab:red", alpha=0.06)
    ax1.axhline(0.5, color="0.7", lw=0.6)
    ax1.set_xlabel("Froude number v^2 / (g l)")
    ax1.set_ylabel("duty factor (mean of 4 legs)")
    ax1.set_title("duty factor vs Froude\n(animal gait transitions after Alexander & Jayes 1983)", fontsize=10)
    ax1.legend()
    ax2.set_xlabel("measured speed (m/s)")
    ax2.set_ylabel("stride frequency (Hz)")
    ax2.set_title("stride frequency vs speed")
    ax2.legend()
    fig.savefig(docs / "reproduce_e_duty_stride.png", dpi=130)


def fig_speed_vs_command(fb: pd.DataFrame, nofb: pd.DataFrame, docs: Path) -> None:
    fig = Figure(figsize=(5, 4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    lim = [0, max(fb.index.max(), 2.6)]
    ax.plot(lim, lim, color="0.8", lw=1, label="measured = command")
    ax.plot(fb.index, fb["speed_mps"], "-o", color="k", label=f"k2 = {K2_PAPER:g}")
    ax.plot(nofb.index, nofb["speed_mps"], "--s", color="0.5", label="k2 = 0")
    ax.set_xlabel("speed command (m/s)")
    ax.set_ylabel("measured speed (m/s), mean over starts that did not fall")
    ax.legend()
    fig.savefig(docs / "reproduce_speed_vs_command.png", dpi=130)


def main() -> None:
    global K2_PAPER
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", default="0.3:1.9:9")
    ap.add_argument("--k2", default=K2_BUNDLED)
    ap.add_argument("--replicates", type=int, default=3)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--out", default="runs/reproduce")
    ap.add_argument("--docs", default="docs")
    ap.add_argument("--schedule", default=None, help="A speed schedule (its [body] is the body) [the bundled one].")
    ap.add_argument("--engine", default="mujoco")
    ap.add_argument("--k2-feedback", type=float, default=None,
                    help="The k2 of the feedback arm (figures a, d, e); it must be a value of --k2 "
                         "[the schedule's [params] k2, else Table 1's 0.08].")
    args = ap.parse_args()
    if args.k2_feedback is None:
        from quadgait.inputs.schedule import load_schedule

        own = load_schedule(args.schedule) if args.schedule else load_schedule()
        args.k2_feedback = float(own.params.get("load_feedback_gain", K2_PAPER))
    K2_PAPER = args.k2_feedback
    docs = Path(args.docs)
    docs.mkdir(parents=True, exist_ok=True)
    table = run(args)
    fb, nofb = by_speed(table, K2_PAPER), by_speed(table, 0.0)
    fig_profiles(table, docs)
    fig_heatmap(table, docs)
    tilts = tilt_analysis(table, docs)
    fig_duty_stride(fb, nofb, docs)
    fig_speed_vs_command(fb, nofb, docs)
    results = fb.add_suffix("_feedback").join(nofb.add_suffix("_k2_0"))
    results.insert(0, "k2_feedback", K2_PAPER)
    results.to_csv(docs / "reproduce_results.csv", float_format="%.4g")
    tilts.to_csv(docs / "reproduce_tilt.csv", index=False)
    pd.set_option("display.width", 200)
    print(f"feedback arm: k2 = {K2_PAPER:g}")
    print(results[["gait_feedback", "gaits_feedback", "speed_mps_feedback", "gait_k2_0", "gaits_k2_0",
                   "speed_mps_k2_0", "duty_feedback", "froude_feedback"]].to_string(float_format=lambda v: f"{v:.2f}"))
    print(f"body: {default_body().total_mass:.2f} kg")


if __name__ == "__main__":
    main()
