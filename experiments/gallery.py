"""Check a gait found by the campaign or the atlas, and write its gallery entry (issue 12).

For one parameter set (a [params] + [body] TOML file, or a campaign's best.json):

- ``--starts`` random CPG starts (12 s, last 8 s analysed, MuJoCo C): the footfall and CPG gaits,
  their family count and leads, speeds, phases;
- the same with k2 = 0 (the family must not appear: the loading feedback makes it);
- Table 1 on the same body (it must trot at 1.1 +/- 0.1 m/s).

With ``--write NAME`` it writes ``quadgait/assets/gaits/NAME.toml`` (the set, the body, and in [meta]
a seed that shows NAME, the counts and the speeds) and ``docs/gallery/NAME.png`` (the
gait diagram of that seed over its CPG's stance phases).

Usage: python experiments/gallery.py runs/gallop/best.json --write gallop_transverse_left
"""
from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from quadgait import body as B
from quadgait.analysis.summary import analyze_rollout
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.inputs.paramfile import read_params, write_params
from quadgait.model import params as P
from quadgait.resources import asset
from quadgait.analysis.naming import without_lead

ROOT = Path(__file__).resolve().parent.parent
BODY_NAMES = tuple(B.BODY_PARAMETERS)
CONFIG = SimConfig(duration=12.0, record_window=8.0, engine="mujoco")
_config = {"value": CONFIG}


def load(path: str) -> tuple[dict[str, float], dict[str, float]]:
    p = Path(path)
    if p.suffix == ".json":
        values = json.loads(p.read_text())["values"]
        return ({k: v for k, v in values.items() if k not in BODY_NAMES},
                {k: v for k, v in values.items() if k in BODY_NAMES})
    return read_params(p)


def runs(model: dict[str, float], body_values: dict[str, float], seeds):
    base = B.default_body()
    body = B.variants([body_values] * len(seeds), base) if body_values else base
    params = P.with_overrides(P.broadcast(P.TABLE1, len(seeds)), {k: np.full(len(seeds), v) for k, v in model.items()})
    rollout = simulate(params, seeds=np.asarray(seeds, np.uint32), body=body, config=_config["value"])
    return rollout, analyze_rollout(rollout, base)


def describe(label: str, a, seeds) -> dict:
    fams = Counter(without_lead(g) for g in a.gait)
    print(f"{label}: footfall {dict(Counter(a.gait.tolist()))}; CPG {dict(Counter(a.cpg_gait.tolist()))}; "
          f"speed {np.round(a.speed, 3).tolist()}")
    return {"gaits": a.gait.tolist(), "cpg_gaits": a.cpg_gait.tolist(), "families": dict(fams),
            "speeds": np.round(a.speed, 3).tolist(), "seeds": [int(s) for s in seeds],
            "phases": np.round(a.phase[:, 1:], 3).tolist(), "quality": a.gait_quality.tolist()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source")
    ap.add_argument("--starts", type=int, default=6)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--write", default=None, metavar="GAIT_NAME")
    ap.add_argument("--load-signal", default="foot_normal", choices=("foot_normal", "knee_axial"))
    ap.add_argument("--swing-rule", default="flexor_over_extensor", choices=("flexor_over_extensor", "flexor_active"))
    args = ap.parse_args()
    if args.load_signal != "foot_normal" or args.swing_rule != "flexor_over_extensor":
        import dataclasses

        if args.write:
            raise SystemExit("gallery files are written with the default readings only")
        _config["value"] = dataclasses.replace(CONFIG, load_signal=args.load_signal, swing_rule=args.swing_rule)
    model, body_values = load(args.source)
    seeds = np.random.SeedSequence(args.seed).generate_state(args.starts)
    _, a = runs(model, body_values, seeds)
    found = describe("the set", a, seeds)
    _, a0 = runs({**model, "load_feedback_gain": 0.0}, body_values, seeds)
    without = describe("k2 = 0", a0, seeds)
    _, t1 = runs({}, body_values, seeds[:3])
    trot = describe("Table 1 on this body", t1, seeds[:3])
    summary = {"set": found, "k2_0": without, "table1": trot}
    if args.write:
        name = args.write
        hits = [i for i, g in enumerate(a.gait) if g == name]
        if not hits:
            raise SystemExit(f"no start shows {name}: {a.gait.tolist()}")
        i = hits[0]
        meta = {"gait": name, "seed": int(seeds[i]), "engine": "mujoco", "duration": 12.0, "window": 8.0,
                "speed_mps": float(a.speed[i]), "phases_LH_RF_RH": [float(x) for x in a.phase[i, 1:]],
                "family_starts": f"{found['families'].get(without_lead(name), 0)} of {args.starts}",
                "gaits_over_starts": ", ".join(a.gait.tolist()),
                "k2_0_gaits": ", ".join(a0.gait.tolist()),
                "table1_on_this_body": ", ".join(f"{g} {s:.2f} m/s" for g, s in zip(t1.gait, t1.speed)),
                "source": str(args.source)}
        path = write_params(asset("gaits") / f"{name}.toml", model, body_values, meta)
        from quadgait.viz import plot

        rollout, one = runs(model, body_values, [seeds[i]])
        rec = rollout.recording
        png = ROOT / "docs" / "gallery" / f"{name}.png"
        T = int(round(1.5 / rollout.record_dt))
        plot.gait_diagram(rec.contact[0, -T:], rollout.record_dt, one.row(0), path=png,
                          t0=rollout.record_start + (rec.contact.shape[1] - T) * rollout.record_dt,
                          swing=rec.swing[0, -T:])
        print(f"wrote {path} and {png}")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
