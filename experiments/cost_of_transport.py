"""Cost of transport per gait over speed, and where the model's transitions sit against the cost crossings (issue 26.1).

For each body (the bundled one, the walk-trot body bundled before 0.6, the gallop body) with its own speed
schedule and k2, a sweep of ``--commands`` speed commands over the schedule's range, each with
k2 = K (the gaits the feedback makes) and k2 = 0 (the hard-wired trot, also beyond its natural
range), from ``--starts`` random starts, 12 s runs, the last 8 s analysed, MuJoCo C.

Cost of transport (quadgait's ``Rollout.cost_of_transport``): the actuators' absolute work over
the analysed window, sum of |tau dtheta| + |F dl| (negative work costs too, as in muscle), over
weight x distance, m g d. Per run: its footfall gait family, its measured speed and its cost.

From the runs it finds:
- the model's transition speeds: along the k2 = K arm, between the commands whose modal families
  change (walk -> trot, trot -> canter/gallop), at the mean measured speeds either side;
- the cost crossings: in the speed range where neighbouring groups were both measured (the k2 = 0
  trots extend the trot beyond its natural range), where local linear fits of their costs cross;
  else which is cheaper over that whole range, and by how much (:func:`crossings`).

Beside them, for the bundled body, the hysteresis band of each transition from the speed ramps
(``docs/ramp_hysteresis.csv``, written by ``experiments/hysteresis.py``): at the body's k2, the mean
measured speed where the change settles going up and where it comes back coming down, from the
slowest ramp that changed both ways (:func:`hysteresis_bands`).

Writes ``<out>/cot_runs.parquet``, ``docs/energetics/cot.json`` and a figure per body in the style of
Hoyt & Taylor (1981): cost against speed per gait, transitions, crossings and hysteresis bands marked.

Usage: python experiments/cost_of_transport.py --out runs/cot [--commands 16 --starts 4]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from quadgait.analysis.naming import GAIT_CHANGES, family
from quadgait.inputs.schedule import load_schedule
from quadgait.workflows import sweep as sw

DOCS = Path(__file__).resolve().parents[1] / "docs" / "energetics"
BODIES = {"bundled": ("speed_schedule.toml", None), "walktrot": ("speed_schedule_walktrot.toml", 0.08),
          "gallop": ("speed_schedule_gallop.toml", 0.08)}  # None: the schedule's own [params] k2
RAMPS = Path(__file__).resolve().parents[1] / "docs" / "ramp_hysteresis.csv"
RAMP_BODY = "bundled"  # the body experiments/hysteresis.py ramps
ORDER = ("walk", "trot", "fast")  # canter and transverse gallop together, as the headline has them
COLORS = {"walk": "tab:blue", "trot": "tab:green", "fast": "tab:purple"}


def group(fam: str) -> str | None:
    return "fast" if fam in ("canter", "gallop_transverse", "gallop_rotary") else fam if fam in ("walk", "trot") else None


def runs_of(name: str, schedule_file: str, k2: float | None, commands: int, starts: int, out: Path) -> pd.DataFrame:
    schedule = load_schedule(schedule_file)
    k2 = float(schedule.params.get("load_feedback_gain", 0.08)) if k2 is None else k2
    lo, hi = schedule.range
    spec = sw.SweepSpec(axes=(sw.parse_axis(f"speed={lo}:{hi}:{commands}"), sw.parse_axis(f"k2=0,{k2}")),
                        replicates=starts, duration=12.0, window=8.0, engine="mujoco", schedule=schedule_file)
    sw.run_sweep(spec, out / name)
    t = sw.read_sweep(out / name)
    t = t.assign(body=name, K=k2, arm=np.where(np.isclose(t["load_feedback_gain"], 0.0), "k2=0", "k2=K"),
                 family=[("fell" if f else family(g)) for g, f in zip(t["gait"], t["fell"])])
    t["group"] = [group(f) for f in t["family"]]
    return t


def transitions(t: pd.DataFrame) -> list[dict]:
    """Where the k2 = K arm's modal group changes along the commands."""
    k = t[t["arm"] == "k2=K"]
    rows = []
    for cmd, g in k.groupby("speed_command"):
        counts = g["group"].value_counts()
        rows.append((cmd, counts.index[0] if len(counts) else None, g.loc[g["group"].notna(), "speed_mps"].mean()))
    out = []
    for (c0, g0, v0), (c1, g1, v1) in zip(rows, rows[1:]):
        if g0 in ORDER and g1 in ORDER and ORDER.index(g1) == ORDER.index(g0) + 1:
            out.append({"from": g0, "to": g1, "command": [float(c0), float(c1)],
                        "speed_mps": float(np.nanmean([v0, v1])), "between": [float(v0), float(v1)]})
    return out


def crossings(t: pd.DataFrame, margin: float = 0.1) -> list[dict]:
    """Where neighbouring groups' costs cross: in the speed range where both were measured, a linear
    fit of each group's cost on its runs within ``margin`` of that range (local, so that the trot's
    curvature over its whole range does not move the crossing); the difference's sign change is the
    crossing, else which group is cheaper over the whole common range and by how much."""
    ok = t[t["group"].notna() & np.isfinite(t["cot"]) & np.isfinite(t["speed_mps"]) & ~t["fell"]]
    out = []
    for a, b in zip(ORDER, ORDER[1:]):
        ra, rb = ok[ok["group"] == a], ok[ok["group"] == b]
        if len(ra) < 3 or len(rb) < 3:
            out.append({"between": [a, b], "speed_mps": None, "note": "a group has too few runs"})
            continue
        lo, hi = max(ra["speed_mps"].min(), rb["speed_mps"].min()), min(ra["speed_mps"].max(), rb["speed_mps"].max())
        if hi - lo < 0.02:
            out.append({"between": [a, b], "speed_mps": None, "note": "no common speed range"})
            continue
        fits = {}
        for g, rows in ((a, ra), (b, rb)):
            near = rows[(rows["speed_mps"] >= lo - margin) & (rows["speed_mps"] <= hi + margin)]
            near = near if len(near) >= 3 and np.ptp(near["speed_mps"]) > 0.02 else rows
            fits[g] = np.polyfit(near["speed_mps"], near["cot"], 1)
        v = np.linspace(lo, hi, 101)
        d = np.polyval(fits[a], v) - np.polyval(fits[b], v)  # > 0: b is the cheaper
        change = np.nonzero(np.diff(np.sign(d)))[0]
        row = {"between": [a, b], "common_range": [float(lo), float(hi)], "fits": {g: [float(x) for x in p]
                                                                                   for g, p in fits.items()}}
        if len(change):
            row["speed_mps"] = float(v[change[0]])
        else:
            share = float(np.mean(d / np.polyval(fits[b], v)))
            row.update(speed_mps=None, cheaper=b if share > 0 else a, by=round(abs(share), 3))
        out.append(row)
    return out


def hysteresis_bands(k2: float, path: Path = RAMPS) -> list[dict]:
    """Per transition (walk -> trot, trot -> canter/gallop), the ramps' band at ``k2``: mean measured speed
    going up and coming down, from the slowest ramp time with a pair both ways ([] without the file)."""
    if not path.exists():
        return []
    h = pd.read_csv(path)
    h = h[np.isclose(h["load_feedback_gain"], k2)]
    out = []
    for slow, fast in GAIT_CHANGES.values():
        rows = h[(h["from"] == slow) & h["to"].isin(fast)]
        if rows.empty:
            continue
        rt = float(rows["ramp_time"].max())
        r = rows[rows["ramp_time"] == rt]
        out.append({"from": slow, "to": "trot" if slow == "walk" else "fast", "ramp_time": rt, "n": len(r),
                    "up_speed": float(r["up_speed"].mean()), "down_speed": float(r["down_speed"].mean())})
    return out


def figure(name: str, t: pd.DataFrame, trans: list[dict], cross: list[dict], path: Path,
           bands: list[dict] = ()) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = t[t["group"].notna() & np.isfinite(t["cot"]) & ~t["fell"]]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for g in ORDER:
        for arm, marker in (("k2=K", "o"), ("k2=0", "x")):
            rows = ok[(ok["group"] == g) & (ok["arm"] == arm)]
            if len(rows):
                ax.scatter(rows["speed_mps"], rows["cot"], s=18, marker=marker, color=COLORS[g],
                           label=f"{'canter/gallop' if g == 'fast' else g} ({arm})", alpha=0.8)
    for c in cross:
        if c.get("common_range"):
            v = np.linspace(*c["common_range"], 20)
            for g, p in c["fits"].items():
                ax.plot(v, np.polyval(p, v), color=COLORS[g], lw=1.5)
        if c.get("speed_mps") is not None:
            ax.axvline(c["speed_mps"], color="k", ls=":", lw=1)
    for tr in trans:
        ax.axvspan(*sorted(tr["between"]), color="0.85", zorder=0)
    for b in bands:
        ax.axvspan(b["down_speed"], b["up_speed"], facecolor="none", edgecolor="0.4", hatch="//", lw=0, zorder=0,
                   label=f"ramp hysteresis {b['from']} <-> {'canter' if b['to'] == 'fast' else b['to']}")
    ax.set_xlabel("measured speed (m/s)")
    ax.set_ylabel("cost of transport, |work| / (m g d)")
    ax.set_title(f"{name} body: cost per gait (grey: the model's transitions; hatched: the ramps' hysteresis;\n"
                 "lines: local fits over the common speed range; dotted: a cost crossing)", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/cot")
    ap.add_argument("--commands", type=int, default=16)
    ap.add_argument("--starts", type=int, default=4)
    args = ap.parse_args()
    out = Path(args.out)
    DOCS.mkdir(parents=True, exist_ok=True)
    summary = {"settings": {"commands": args.commands, "starts": args.starts, "duration": 12.0, "window": 8.0,
                            "engine": "mujoco", "cost": "sum |tau dtheta| + |F dl| over the window / (m g d)"}}
    tables = []
    for name, (schedule_file, k2) in BODIES.items():
        t = runs_of(name, schedule_file, k2, args.commands, args.starts, out)
        tables.append(t)
        trans, cross = transitions(t), crossings(t)
        bands = hysteresis_bands(float(t["K"].iloc[0])) if name == RAMP_BODY else []
        figure(name, t, trans, cross, DOCS / f"cot_{name}.png", bands)
        per = (t[t["group"].notna() & ~t["fell"]].groupby(["arm", "group"])
               .agg(runs=("cot", "size"), cot=("cot", "median"), speed_lo=("speed_mps", "min"),
                    speed_hi=("speed_mps", "max")).round(3).reset_index().to_dict("records"))
        summary[name] = {"schedule": schedule_file, "K": float(t["K"].iloc[0]), "runs": len(t),
                         "fell": int(t["fell"].sum()), "transitions": trans, "crossings": cross, "groups": per}
        if bands:
            summary[name]["hysteresis"] = bands
        print(f"{name}: {len(t)} runs; transitions {[(x['from'], x['to'], round(x['speed_mps'], 2)) for x in trans]}; "
              f"crossings {[(c['between'], c.get('speed_mps'), c.get('cheaper'), c.get('by'), c.get('note')) for c in cross]}",
              flush=True)
    pd.concat(tables, ignore_index=True).to_parquet(out / "cot_runs.parquet", index=False)
    (DOCS / "cot.json").write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
