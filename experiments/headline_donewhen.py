"""The one-body headline's check as a user runs it (issue 21's "done when"), in both engines.

For a schedule file (its [body] and its one k2 in [params]) it runs, per engine, the two sweeps

    quadgait sweep --schedule FILE --axis speed=LO:HI:8 --set k2=K --replicates 2 --duration 12 --engine E
    quadgait sweep --schedule FILE --axis speed=LO:HI:8 --set k2=0 --replicates 2 --duration 12 --engine E

over the schedule's whole range, then reads, per command and arm, the footfall gait families of
its two runs and says whether:

- k2 = K walks at the slowest command, trots at the command nearest 1.1 m/s, and canters or
  gallops (transverse) at the fastest, with the families in that order of speed;
- k2 = 0 trots at every command (a fall allowed at the top one), with no footfall walk, canter or
  gallop anywhere.

Each is judged twice: on every run (strict), and on each command's modal family (modal);
``done_when`` is all of them but ``order`` (the families in order of speed at every command, which
the issue does not ask for and this script reports beside).
Writes the tables under ``--out`` (resumable sweeps) and ``<out>/donewhen.json``.

Usage: python experiments/headline_donewhen.py --schedule quadgait/assets/speed_schedule.toml --out runs/donewhen
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from quadgait.analysis.naming import family
from quadgait.config import default_window
from quadgait.inputs.schedule import load_schedule
from quadgait.workflows import sweep as sw

RANK = {"walk": 0, "trot": 1, "canter": 2, "gallop_transverse": 2, "gallop_rotary": 2}
FAST = ("canter", "gallop_transverse", "gallop_rotary")


def families(table, k2: float) -> list[tuple[float, list[str]]]:
    rows = table[np.isclose(table["load_feedback_gain"], k2)]
    out = []
    for cmd, group in rows.groupby("speed_command"):
        out.append((float(cmd), ["fell" if f else family(g) for g, f in zip(group["gait"], group["fell"])]))
    return out


def judge(k_arm, control) -> dict[str, dict[str, bool]]:
    cmds = [c for c, _ in k_arm]
    mid = int(np.argmin(np.abs(np.asarray(cmds) - 1.1)))
    verdict = {}
    for mode in ("strict", "modal"):
        def pick(fams):
            return fams if mode == "strict" else [Counter(fams).most_common(1)[0][0]]

        k = [pick(f) for _, f in k_arm]
        c = [pick(f) for _, f in control]
        ranks = [RANK.get(Counter(f).most_common(1)[0][0], -1) for f in k]
        verdict[mode] = {
            "walk_slow": all(x == "walk" for x in k[0]),
            "trot_middle": all(x == "trot" for x in k[mid]),
            "fast_end": all(x in FAST for x in k[-1]),
            "order": all(r >= 0 for r in ranks) and all(a <= b for a, b in zip(ranks, ranks[1:])),
            "control_trot": all(x == "trot" or (x == "fell" and i == len(c) - 1) for i, f in enumerate(c) for x in f),
            "control_clean": not any(x in ("walk", *FAST) for f in c for x in f),
        }
        # The words: the slow end, the middle, the fast end and the control ("order" is reported beside).
        verdict[mode]["done_when"] = all(v for k, v in verdict[mode].items() if k != "order")
    return verdict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--schedule", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--engines", nargs="+", default=["mujoco", "mjx"])
    ap.add_argument("--window", type=float, default=None,
                    help="Seconds analysed [the sweep's default for 12 s: the last 4 s, as the issue's command has it].")
    args = ap.parse_args()
    schedule = load_schedule(args.schedule)
    k2 = float(schedule.params["load_feedback_gain"])
    lo, hi = schedule.range
    window = default_window(12.0) if args.window is None else args.window
    result = {"schedule": args.schedule, "k2": k2, "range": [lo, hi], "window": window}
    for engine in args.engines:
        tables = {}
        for arm, value in (("K", k2), ("0", 0.0)):
            spec = sw.SweepSpec(axes=(sw.parse_axis(f"speed={lo}:{hi}:8"),), overrides=(("load_feedback_gain", value),),
                                replicates=2, duration=12.0, window=window, engine=engine, schedule=args.schedule)
            out = Path(args.out) / f"{engine}-k2-{arm}-w{window:g}"
            sw.run_sweep(spec, out)
            tables[arm] = sw.read_sweep(out)
        table = tables["K"]
        k_arm, control = families(tables["K"], k2), families(tables["0"], 0.0)
        speeds = {float(c): float(v) for c, v in
                  table[np.isclose(table["load_feedback_gain"], k2)].groupby("speed_command")["speed_mps"].mean().items()}
        result[engine] = {"k2=K": {f"{c:.2f}": f for c, f in k_arm}, "k2=0": {f"{c:.2f}": f for c, f in control},
                          "speed_K": {f"{c:.2f}": round(v, 3) for c, v in speeds.items()},
                          "verdict": judge(k_arm, control)}
        print(f"{engine}:")
        for (c, f), (_, g) in zip(k_arm, control):
            print(f"  {c:.2f} m/s  k2=K {' '.join(f):40s} k2=0 {' '.join(g)}")
        print(f"  verdict: {json.dumps(result[engine]['verdict'])}", flush=True)
    Path(args.out, "donewhen.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
