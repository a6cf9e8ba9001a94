"""Check a gait found by the campaign or the atlas, and write its gallery entry (issue 12).

For one parameter set (a [params] + [body] TOML file, a campaign's best.json, or with ``--speed V``
a speed schedule at V m/s with its [params] k2 and its [body]):

- ``--starts`` random CPG starts (12 s, last 8 s analysed, MuJoCo C): the footfall and CPG gaits,
  their family count and leads, speeds, phases;
- the same with k2 = 0 (the family must not appear: the loading feedback makes it);
- Table 1 on the same body (it must trot at 1.1 +/- 0.1 m/s);
- with ``--engines mujoco,mjx`` the starts and the k2 = 0 control again in MJX (recorded as ``*_mjx``).

With ``--write NAME`` it writes ``quadgait/assets/gaits/NAME.toml`` (the set, the body, and in [meta]
a seed that shows NAME, the counts and the speeds) and ``docs/gallery/NAME.png`` (the
gait diagram of that seed over its CPG's stance phases).

Usage: python experiments/gallery.py runs/gallop/best.json --write gallop_transverse_left
       python experiments/gallery.py quadgait/assets/speed_schedule.toml --speed 1.9 --starts 4 --engines mujoco,mjx
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from collections import Counter
from pathlib import Path

import numpy as np

from quadgait import body as B
from quadgait.analysis.naming import without_lead
from quadgait.analysis.summary import analyze_rollout
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.inputs.paramfile import read_params, write_params
from quadgait.model import params as P
from quadgait.resources import asset

ROOT = Path(__file__).resolve().parent.parent
BODY_NAMES = tuple(B.BODY_PARAMETERS)
CONFIG = SimConfig(duration=12.0, record_window=8.0, engine="mujoco")
_config = {"value": CONFIG}


def load(path: str, speed: float | None = None) -> tuple[dict[str, float], dict[str, float]]:
    p = Path(path)
    if speed is not None:
        from quadgait.inputs.schedule import load_schedule

        schedule = load_schedule(p)
        at = {k: float(np.asarray(v).reshape(-1)[0]) for k, v in schedule.params_at([speed]).items()}
        return {**at, **schedule.params}, dict(schedule.body)
    if p.suffix == ".json":
        values = json.loads(p.read_text())["values"]
        return ({k: v for k, v in values.items() if k not in BODY_NAMES},
                {k: v for k, v in values.items() if k in BODY_NAMES})
    return read_params(p)


def runs(model: dict[str, float], body_values: dict[str, float], seeds, engine: str = "mujoco"):
    base = B.default_body()
    body = B.variants([body_values] * len(seeds), base) if body_values else base
    params = P.with_overrides(P.broadcast(P.TABLE1, len(seeds)), {k: np.full(len(seeds), v) for k, v in model.items()})
    config = _config["value"] if engine == "mujoco" else dataclasses.replace(_config["value"], engine=engine)
    rollout = simulate(params, seeds=np.asarray(seeds, np.uint32), body=body, config=config)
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
    ap.add_argument("--write", default=None, metavar="GAIT_NAME[,GAIT_NAME]")
    ap.add_argument("--speed", type=float, default=None, help="SOURCE is a speed schedule: the set at this command.")
    ap.add_argument("--engines", default="mujoco", help="mujoco, or mujoco,mjx: the starts again in MJX.")
    ap.add_argument("--note", default=None, help="What [meta] source says the set came from [SOURCE].")
    ap.add_argument("--load-signal", default="foot_normal", choices=("foot_normal", "knee_axial"))
    ap.add_argument("--swing-rule", default="flexor_over_extensor", choices=("flexor_over_extensor", "flexor_active"))
    args = ap.parse_args()
    if args.load_signal != "foot_normal" or args.swing_rule != "flexor_over_extensor":
        if args.write:
            raise SystemExit("gallery files are written with the default readings only")
        _config["value"] = dataclasses.replace(CONFIG, load_signal=args.load_signal, swing_rule=args.swing_rule)
    model, body_values = load(args.source, args.speed)
    seeds = np.random.SeedSequence(args.seed).generate_state(args.starts)
    _, a = runs(model, body_values, seeds)
    found = describe("the set", a, seeds)
    _, a0 = runs({**model, "load_feedback_gain": 0.0}, body_values, seeds)
    without = describe("k2 = 0", a0, seeds)
    _, t1 = runs({}, body_values, seeds[:3])
    trot = describe("Table 1 on this body", t1, seeds[:3])
    summary = {"set": found, "k2_0": without, "table1": trot}
    other = {}
    for engine in [e for e in args.engines.split(",") if e != "mujoco"]:
        _, ae = runs(model, body_values, seeds, engine)
        _, ae0 = runs({**model, "load_feedback_gain": 0.0}, body_values, seeds, engine)
        summary[engine] = describe(f"the set, {engine}", ae, seeds)
        summary[f"k2_0_{engine}"] = describe(f"k2 = 0, {engine}", ae0, seeds)
        other[engine] = (ae, ae0)
    for name in (args.write.split(",") if args.write else []):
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
                "source": args.note or (str(args.source) + (f" at {args.speed:g} m/s" if args.speed is not None else ""))}
        for engine, (ae, ae0) in other.items():
            fams = Counter(without_lead(g) for g in ae.gait)
            meta[f"family_starts_{engine}"] = f"{fams.get(without_lead(name), 0)} of {args.starts}"
            meta[f"gaits_over_starts_{engine}"] = ", ".join(ae.gait.tolist())
            meta[f"k2_0_gaits_{engine}"] = ", ".join(ae0.gait.tolist())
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
