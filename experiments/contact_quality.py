"""Contact quality: the data behind the gait analysis's contact thresholds (issue 16).

Runs the demo sweep (quadgait/assets/demo_sweep.toml) and the speed x k2 map (32 x 32 = 1024 sets on
the speed schedule, 10 s, last 5 s analysed) and keeps every set's recording (foot contacts and
the CPG's swing phases), then:

1. the distributions of contact and gap durations (debounced contacts, split by where they lie
   in the CPG's rhythm: contacts inside a CPG stance / entirely inside a CPG swing = scuffs; gaps
   inside one CPG stance = stutters / gaps that hold a CPG swing) -> docs/contact_durations.png;
2. a sensitivity table: how many sets change name (footfall gait, CPG gait, quality flag) when
   each threshold of quadgait.analysis.gait moves by -50 % / +50 % -> docs/gait_thresholds.csv;
3. the gait counts of both maps with today's thresholds, both gaits -> printed.

Usage: python experiments/contact_quality.py [--engine mjx|mujoco] [--collect-only]
Recordings are kept under experiments/_data/ (not versioned); delete them to rerun the physics.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "experiments" / "_data"
DOCS = ROOT / "docs"


def _specs(engine: str):
    from quadgait.workflows import sweep as sw

    settings, axes, model, body = sw.spec_from_file(sw.DEMO_SWEEP)
    demo = sw.SweepSpec(axes=tuple(axes), overrides=tuple(sorted(model.items())),
                        body_overrides=tuple(sorted(body.items())), engine=engine, **settings)
    speed_k2 = sw.SweepSpec(axes=(sw.parse_axis("k2=0:0.16:32"), sw.parse_axis("speed=0.3:1.8:32")),
                            duration=10.0, window=5.0, engine=engine)
    return {"demo": demo, "speed_k2": speed_k2}


def collect(name: str, spec) -> dict:
    """Recordings of every set of a sweep (cached in experiments/_data/<name>_<engine>.npz)."""
    from quadgait.engines.simulate import simulate
    from quadgait.workflows import sweep as sw

    path = DATA / f"{name}_{spec.engine}.npz"
    if path.exists():
        return dict(np.load(path))
    spec = sw.validate_spec(spec)
    sets = sw.design(spec)
    body = spec.body()
    parts = {k: [] for k in ("contact", "swing", "trunk_pos", "trunk_quat", "load", "fell")}
    t0 = time.perf_counter()
    for k in range(0, len(sets), spec.chunk):
        block = sets.iloc[k: k + spec.chunk]
        params, seeds, target = sw._chunk_inputs(spec, block, body)
        r = simulate(params, seeds=seeds, body=target, config=spec.config())
        n = len(block)
        rec = r.recording
        for f in ("contact", "swing", "trunk_pos", "trunk_quat", "load"):
            parts[f].append(np.asarray(getattr(rec, f))[:n])
        parts["fell"].append((r.fell | r.diverged)[:n])
        dt = r.record_dt
        print(f"{name}: {k + n}/{len(sets)} sets, {time.perf_counter() - t0:.0f} s", flush=True)
    out = {f: np.concatenate(v) for f, v in parts.items()}
    out["dt"] = np.float64(dt)
    for c in sets.columns:
        out[f"axis_{c}"] = sets[c].to_numpy()
    DATA.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **out)
    return out


def _analyze(d, thresholds=None):
    from quadgait.analysis import gait as G

    th = thresholds or G.THRESHOLDS
    return G.analyze(d["contact"], float(d["dt"]), swing=d["swing"], fell=d["fell"], thresholds=th)


def durations(d) -> dict:
    """Run durations (ms) of one map: raw contacts and gaps, raw CPG phases, and the debounced
    contacts and gaps split by where they lie in the (debounced) CPG rhythm."""
    from quadgait.analysis import gait as G

    dt = float(d["dt"])
    ok = ~d["fell"]
    c4 = G._legs_first(d["contact"][ok])
    s4 = ~G._legs_first(d["swing"][ok])
    rows = (c4.shape[0] * c4.shape[1], c4.shape[2])
    raw = G._encode(c4.reshape(rows))
    cpg_raw = G._encode(s4.reshape(rows))
    deb = G._debounce_runs(raw, G._samples(G.DEBOUNCE_S, dt))
    cpg = G._debounce_runs(cpg_raw, G._samples(G.DEBOUNCE_S, dt))
    scuff, stutter, _ = G._against_cpg(deb, cpg)  # the analysis's own rules
    ms = lambda r, m: r.length[m] * dt * 1e3  # noqa: E731
    ins, dins = raw.inside(), deb.inside()
    return {
        "raw contacts": ms(raw, ins & raw.value), "raw gaps": ms(raw, ins & ~raw.value),
        "CPG stances (raw)": ms(cpg_raw, cpg_raw.inside() & cpg_raw.value),
        "CPG swings (raw)": ms(cpg_raw, cpg_raw.inside() & ~cpg_raw.value),
        "contacts in a CPG stance": ms(deb, dins & deb.value & ~scuff),
        "scuffs (contacts inside one CPG swing)": ms(deb, scuff),
        "stutter gaps (inside one CPG stance)": ms(deb, stutter),
        "swing gaps": ms(deb, dins & ~deb.value & ~stutter),
    }


def plot_distributions(data, path):
    from matplotlib.figure import Figure

    from quadgait.analysis import gait as G

    fig = Figure(figsize=(11, 9), layout="constrained")
    axes = fig.subplots(3, 2).ravel()
    dt_ms = float(next(iter(data.values()))["dt"]) * 1e3
    # Bin edges halfway between whole samples, spaced about evenly in log (no empty comb bins).
    bins = (np.unique(np.round(np.geomspace(1, 2000 / dt_ms, 70))) - 0.5) * dt_ms
    groups = [("raw contacts", "raw gaps"), ("CPG stances (raw)", "CPG swings (raw)"),
              ("contacts in a CPG stance", "scuffs (contacts inside one CPG swing)"),
              ("swing gaps", "stutter gaps (inside one CPG stance)")]
    dur = {name: durations(d) for name, d in data.items()}
    lines = [(G.DEBOUNCE_S * 1e3, "DEBOUNCE_S"), (G.MIN_STANCE_S * 1e3, "MIN_STANCE_S")]
    for ax, keys in zip(axes[:4], groups):
        for key, color in zip(keys, ("#1f77b4", "#d62728")):
            x = np.concatenate([dur[n][key] for n in dur])
            ax.hist(x, bins=bins, histtype="step", color=color, label=f"{key} ({x.size})")
        for (v, lab), ha in zip(lines, ("right", "left")):
            ax.axvline(v, color="k", ls="--", lw=0.8)
            ax.text(v, 1.02, lab, transform=ax.get_xaxis_transform(), fontsize=7, ha=ha)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("run duration (ms)")
        ax.legend(fontsize=7)
    analyses = {name: _analyze(d) for name, d in data.items()}
    ax = axes[4]
    sb = np.linspace(0, 0.7, 36)
    for locked, color, label in ((True, "#2ca02c", "CPG rhythm named"), (False, "#303030", "CPG irregular")):
        x = np.concatenate([a.phase_spread[(~np.isin(a.cpg_gait, ("irregular", "standing", "fell")) == locked)
                                            & ~a.fell] for a in analyses.values()])
        ax.hist(x[np.isfinite(x)], bins=sb, histtype="step", color=color, label=f"{label} ({np.isfinite(x).sum()})")
    for v, lab in ((G.PHASE_SPREAD_MAX, "PHASE_SPREAD_MAX"), (G.LOCKED_SPREAD_MAX, "LOCKED_SPREAD_MAX")):
        ax.axvline(v, color="k", ls="--", lw=0.8)
        ax.text(v, 1.02, lab, transform=ax.get_xaxis_transform(), fontsize=7, ha="center")
    ax.set_xlabel("footfall phase spread (1 - R)")
    ax.set_ylabel("sets")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax = axes[5]
    rb = np.linspace(0, 1.2, 49)
    for key, color in (("scuff_rate", "#d62728"), ("stutter_rate", "#1f77b4")):
        x = np.concatenate([getattr(a, key)[~a.fell] for a in analyses.values()])
        ax.hist(x[np.isfinite(x)], bins=rb, histtype="step", color=color, label=key)
    ax.axvline(G.QUALITY_RATE, color="k", ls="--", lw=0.8)
    ax.text(G.QUALITY_RATE, 1.02, "QUALITY_RATE", transform=ax.get_xaxis_transform(), fontsize=7, ha="center")
    ax.set_yscale("log")
    ax.set_xlabel("per CPG swing (scuffs) / per CPG stance (stutters)")
    ax.set_ylabel("sets")
    ax.legend(fontsize=7)
    maps = " + ".join(f"{n} ({len(d['fell'])} sets)" for n, d in data.items())
    fig.suptitle(f"contact and gap durations, and per-set spread and rates: {maps}", fontsize=10)
    fig.savefig(path)
    return dur


def sensitivity(data):
    """Sets whose names change when each threshold moves by -50 % / +50 %."""
    import pandas as pd

    from quadgait.analysis import gait as G

    base = {name: _analyze(d) for name, d in data.items()}
    rows = []
    for f in dataclasses.fields(G.Thresholds):
        value = getattr(G.THRESHOLDS, f.name)
        for factor in (0.5, 1.5):
            moved = value * factor
            if f.name == "min_strides":
                moved = int(np.ceil(moved))
            th = dataclasses.replace(G.THRESHOLDS, **{f.name: moved})
            row = {"threshold": f.name, "default": value, "moved_to": moved}
            for name, d in data.items():
                a, b = base[name], _analyze(d, th)
                row[f"{name}_gait_changed"] = int((a.gait != b.gait).sum())
                row[f"{name}_cpg_gait_changed"] = int((a.cpg_gait != b.cpg_gait).sum())
                row[f"{name}_quality_changed"] = int((a.gait_quality != b.gait_quality).sum())
                row[f"{name}_irregular"] = int((b.gait == "irregular").sum())
            rows.append(row)
    return pd.DataFrame(rows)


def counts(data) -> None:
    from collections import Counter

    from quadgait.analysis import gait as G

    for name, d in data.items():
        a = _analyze(d)
        alone = G.analyze(d["contact"], float(d["dt"]), fell=d["fell"])
        print(f"{name} ({len(a)} sets)")
        print("  footfalls alone:    ", dict(Counter(alone.gait.tolist()).most_common()))
        print("  footfalls with CPG: ", dict(Counter(a.gait.tolist()).most_common()))
        print("  CPG gait:           ", dict(Counter(a.cpg_gait.tolist()).most_common()))
        print("  quality:            ", dict(Counter(a.gait_quality.tolist()).most_common()))
        irr = a.gait == "irregular"
        print(f"  irregular footfalls whose CPG gait is named: {int((irr & (a.cpg_gait != 'irregular')).sum())}"
              f"; gaits agree {int(a.gaits_agree.sum())} of {len(a)}")


def report(data, engine) -> None:
    counts(data)
    dur = plot_distributions(data, DOCS / "contact_durations.png")
    for name, groups in dur.items():
        for key, x in groups.items():
            q = np.percentile(x, [1, 5, 50, 95, 99]) if x.size else [np.nan] * 5
            print(f"{name:9s} {key:42s} n={x.size:7d}  p1 {q[0]:6.1f}  p5 {q[1]:6.1f}  median {q[2]:6.1f}"
                  f"  p95 {q[3]:6.1f}  p99 {q[4]:6.1f} ms")
    table = sensitivity(data)
    path = DOCS / f"gait_thresholds{'' if engine == 'mjx' else '_' + engine}.csv"
    table.to_csv(path, index=False)
    print(table.to_string(index=False))
    print(f"wrote {path} and {DOCS / 'contact_durations.png'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", default="mjx")
    ap.add_argument("--collect-only", action="store_true")
    args = ap.parse_args()
    data = {name: collect(name, spec) for name, spec in _specs(args.engine).items()}
    if args.collect_only:
        return
    report(data, args.engine)


if __name__ == "__main__":
    main()
