"""Search for a body on which Table 1, unchanged, trots at 1.1 m/s (the body is ours to design).

The paper gives no masses or lengths (docs/model.md, "The body"). This runs
``quadgait search`` over body variants (stacked MJX models of one structure) with Table 1
fixed: objective ``speed:1.1+gait:trot`` (|speed - 1.1| + 1 if not a trot + phase spread
+ 10 if fell), worst of --seeds random CPG starts. The bundled quadgait/assets/quadruped.xml holds
the body that the project's first CMA-ES search found (docs/model.md, "How the body was
found": trunk 1.763 kg, hips at +/-0.1854 m and
+/-0.0958 m, upper segment 0.1834 kg, moving part 0.1916 kg + 0.01 kg foot); started from
a naive cat-sized body (--naive), this script shows the project's own search getting there.

Usage: python experiments/calibrate_body.py [--naive] [--generations 10] [--population 12]
       [--seeds 2] [--duration 6] [--out runs/calibrate_body]
"""

from __future__ import annotations

import argparse

from quadgait.workflows import search as se

BOUNDS = {
    "trunk_mass": (1.0, 4.0),
    "hip_x": (0.12, 0.25),
    "hip_y": (0.06, 0.12),
    "thigh_mass": (0.05, 0.4),
    "shank_mass": (0.05, 0.4),
}
# A first guess of a cat-sized body (after the first naive body of docs/model.md, "How the body
# was found": 3 kg trunk, 0.15 m hips).
NAIVE = {"trunk_mass": 3.0, "hip_x": 0.15, "hip_y": 0.08, "thigh_mass": 0.3, "shank_mass": 0.3}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--naive", action="store_true", help="start from a naive body instead of the bundled one")
    ap.add_argument("--generations", type=int, default=10)
    ap.add_argument("--population", type=int, default=12)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--out", default="runs/calibrate_body")
    args = ap.parse_args()
    spec = se.SearchSpec(
        vary=tuple(se.Vary(name, "body", lo, hi) for name, (lo, hi) in BOUNDS.items()),
        objective="speed:1.1+gait:trot",
        generations=args.generations,
        population=args.population,
        seeds=args.seeds,
        duration=args.duration,
        window=args.duration / 2,
        start_values=tuple(NAIVE.items()) if args.naive else (),
    )
    report = se.run_search(spec, args.out, on_generation=lambda r: print(
        f"generation {r['generation']}: best {r['best']:.3f}, best so far {r['best_so_far']:.3f}", flush=True))
    print(f"start score {report.start_score:.3f}, best {report.best_score:.3f} after "
          f"{report.generations_done} generations ({report.wall_s:.0f} s)")
    print("best body:", ", ".join(f"{k}={v:.4g}" for k, v in report.best.items()))
    print(f"parameter file: {args.out}/best.toml (quadgait run --params ...)")


if __name__ == "__main__":
    main()
