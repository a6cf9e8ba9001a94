"""The high-speed campaign (issue 12): one body that trots under Table 1 and gallops (or canters) faster.

A CMA-ES search (pycma, in the unit cube) over 4 body parameters and 6 speed parameters
together, on the MuJoCo C engine. Each candidate runs, in one batch with the others:

- its own speed parameters from ``--starts`` random CPG starts (12 s, the last 8 s analysed);
- Table 1 on the same body from one start (the body must still trot at 1.1 +/- 0.1 m/s).

Score (lower is better): the worst over the starts of ``pattern:<target>`` (the phases'
distance to the target family's region, duty outside its range, phase spread, 10 if it fell;
quadgait.workflows.search), + 1 + |speed - 1.1| beyond 0.1 m/s if Table 1 does not trot there, + how much
slower than that trot the candidate runs (plus 0.05 m/s), or with ``--faster-than V`` how much
slower than V m/s. ``--body NAME=LO:HI`` varies another body parameter too (e.g. the foot
contact's softness, contact_timeconst). Every run is kept in ``<out>/runs.parquet``; the best
candidate so far in ``<out>/best.json``.

Usage: python experiments/high_speed_campaign.py --target gallop_transverse --generations 60 --out runs/gallop
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from quadgait.model.params import TABLE1
from quadgait.workflows import search as se
from quadgait.workflows import sweep as sw

BODY = {"trunk_mass": (1.0, 2.5), "hip_x": (0.12, 0.22), "thigh_length": (0.06, 0.11), "shank_mass": (0.1, 0.4)}
SPEED = {"load_feedback_gain": (0.02, 0.3), "descending_drive": (1.4, 2.6), "rise_time": (0.03, 0.07),
         "hip_target_stance": (-1.2, -0.4), "hip_kp_stance": (4.0, 16.0), "knee_kp_stance": (1500.0, 3000.0)}
VARY = {**BODY, **SPEED}
TROT_SPEED, TROT_TOL = 1.1, 0.1


def _spec(n_rows: int) -> sw.SweepSpec:
    axes = tuple(sw.Axis(c, "body" if c in BODY else "model", None, lo, hi) for c, (lo, hi) in VARY.items())
    return sw.SweepSpec(axes=axes, sampling="random", samples=1, duration=12.0, window=8.0, engine="mujoco",
                        chunk=n_rows)


def _values(unit: np.ndarray) -> pd.DataFrame:
    return pd.DataFrame({c: lo + unit[:, j] * (hi - lo) for j, (c, (lo, hi)) in enumerate(VARY.items())})


def evaluate(unit: np.ndarray, generation: int, starts: int, seed: int, target: str,
             faster_than: float | None = None):
    """Scores [n] and the runs of one generation (candidate rows, then Table 1 rows)."""
    vals = _values(unit)
    n = len(vals)
    seeds = np.random.SeedSequence([seed, generation]).generate_state(starts + 1).astype(np.int64)
    own = vals.loc[vals.index.repeat(starts)].reset_index(drop=True)
    own["candidate"], own["role"] = np.repeat(np.arange(n), starts), "candidate"
    own["seed"] = np.tile(seeds[:starts], n)
    t1 = vals.copy()
    for c in SPEED:
        t1[c] = float(getattr(TABLE1, c))
    t1["candidate"], t1["role"], t1["seed"] = np.arange(n), "table1", seeds[starts]
    sets = pd.concat([own, t1], ignore_index=True)
    sets["replicate"] = 0
    sets.index.name = "set_id"
    spec = _spec(len(sets))
    runs = sw.run_chunk(spec, sets.drop(columns=["candidate", "role"]), spec.body())
    runs["candidate"], runs["role"] = sets["candidate"].to_numpy(), sets["role"].to_numpy()
    runs["generation"] = generation
    runs["pattern_score"] = se.score(runs, f"pattern:{target}")
    scores = np.zeros(n)
    for c in range(n):
        mine = runs[(runs.candidate == c) & (runs.role == "candidate")]
        trot = runs[(runs.candidate == c) & (runs.role == "table1")].iloc[0]
        trot_speed = float(trot["speed_mps"]) if np.isfinite(trot["speed_mps"]) else 0.0
        ok = trot["gait"] == "trot" and not trot["fell"] and abs(trot_speed - TROT_SPEED) <= TROT_TOL
        trot_pen = 0.0 if ok else 1.0 + max(0.0, abs(trot_speed - TROT_SPEED) - TROT_TOL)
        fast = np.nan_to_num(mine["speed_mps"].to_numpy(float), nan=0.0).min()
        floor = min(trot_speed, TROT_SPEED) + 0.05 if faster_than is None else faster_than
        scores[c] = mine["pattern_score"].max() + trot_pen + max(0.0, floor - fast)
    return scores, runs


def main() -> None:
    import cma

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", default="gallop_transverse")
    ap.add_argument("--generations", type=int, default=60)
    ap.add_argument("--population", type=int, default=12)
    ap.add_argument("--starts", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sigma", type=float, default=0.3)
    ap.add_argument("--out", default="runs/campaign")
    ap.add_argument("--bounds", action="append", default=[], metavar="NAME=LO:HI",
                    help="Another range for one of the varied parameters (readable name). Repeatable.")
    ap.add_argument("--body", action="append", default=[], metavar="NAME=LO:HI",
                    help="Also vary this body parameter (quadgait.body.BODY_PARAMETERS). Repeatable.")
    ap.add_argument("--faster-than", type=float, default=None, metavar="V",
                    help="Penalise candidates slower than V m/s (default: the body's Table 1 trot + 0.05).")
    args = ap.parse_args()
    from quadgait.body import BODY_PARAMETERS

    def ranged(text: str, flag: str, known) -> tuple[str, tuple[float, float]]:
        name, _, rng = text.partition("=")
        if name not in known:
            raise SystemExit(f"{flag}: {name!r} is not one of {', '.join(known)}")
        lo, hi = (float(x) for x in rng.split(":"))
        return name, (lo, hi)

    for text in args.body:  # another body parameter, varied too
        name, rng = ranged(text, "--body", BODY_PARAMETERS)
        BODY[name] = rng
    for text in args.bounds:  # another range for a varied one
        name, rng = ranged(text, "--bounds", {**BODY, **SPEED})
        (BODY if name in BODY else SPEED)[name] = rng
    VARY.clear()
    VARY.update({**BODY, **SPEED})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    x0 = np.full(len(VARY), 0.5)
    es = cma.CMAEvolutionStrategy(list(x0), args.sigma, {"bounds": [0, 1], "popsize": args.population,
                                                       "seed": args.seed + 1, "verbose": -9})
    best = {"score": np.inf}
    all_runs = []
    t0 = time.perf_counter()
    for g in range(args.generations):
        unit = np.clip(np.asarray(es.ask()), 0, 1)
        scores, runs = evaluate(unit, g, args.starts, args.seed, args.target, args.faster_than)
        es.tell(list(unit), list(scores))
        all_runs.append(runs)
        i = int(np.argmin(scores))
        if scores[i] < best["score"]:
            mine = runs[(runs.candidate == i)]
            best = {"score": float(scores[i]), "generation": g, "values": _values(unit[i:i + 1]).iloc[0].to_dict(),
                    "gaits": mine["gait"].tolist(), "roles": mine["role"].tolist(),
                    "speeds": mine["speed_mps"].round(3).tolist(), "seeds": mine["seed"].tolist(),
                    "phases": mine[["phase_LH", "phase_RF", "phase_RH"]].round(3).values.tolist()}
            (out / "best.json").write_text(json.dumps(best, indent=1))
        pd.concat(all_runs, ignore_index=True).to_parquet(out / "runs.parquet", index=False)
        fam = runs[runs.role == "candidate"]["gait"].value_counts().to_dict()
        print(f"gen {g}: best {scores[i]:.3f} (so far {best['score']:.3f}), {time.perf_counter() - t0:.0f} s; {fam}",
              flush=True)
    print(json.dumps({"target": args.target, "faster_than": args.faster_than, "generations": args.generations,
                      "population": args.population,
                      "starts": args.starts, "runs": int(sum(len(r) for r in all_runs)),
                      "wall_s": round(time.perf_counter() - t0, 1), "ranges": VARY, "best": best}, indent=1))


if __name__ == "__main__":
    main()
