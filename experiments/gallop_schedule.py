"""The speed schedule of the gallop body: write quadgait/assets/speed_schedule_gallop.toml (issue 12, item 5).

The gallery's gaits (docs/gallery.md) come from one body, the gallop body. This script
builds that body's speed schedule at one loading-feedback gain, Table 1's k2 = 0.08, from
knots that are found by ``quadgait search`` on that body. Each knot's parameters may move
only in the seed's directions (a)-(e) from its neighbour, the same rule as the bundled
schedule:

- 0.33 m/s: the bundled schedule's 0.3 m/s knot, unchanged (it walks on this body too);
- the middle knot: ``quadgait search --objective pattern:trot+speed:0.8`` with every speed
  parameter bounded between the 0.3 m/s knot and Table 1 (runs/sched_mid);
- 1.1 m/s: Table 1;
- the fast knot: ``quadgait search --objective pattern:gallop_transverse+speed:1.8`` with
  every speed parameter bounded from Table 1 toward the fast end (runs/sched_gallop).

The searches' commands are in docs/reproduction.md. Each knot's command speed is its measured
speed (mean over 4 starts, MuJoCo C, 12 s, last 8 s analysed, k2 = 0.08), rounded to 0.01 m/s,
except Table 1's 1.1 m/s.

Usage: python experiments/gallop_schedule.py runs/sched_mid/best.toml runs/sched_gallop/best.toml
       [--out quadgait/assets/speed_schedule_gallop.toml]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import tomli_w

from quadgait import body as B
from quadgait.analysis.summary import analyze_rollout
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.inputs.paramfile import read_params
from quadgait.inputs.schedule import (
    SPEED_PARAMETERS,
    TABLE1_SPEED,
    SpeedSchedule,
    default_schedule,
)
from quadgait.model import params as P
from quadgait.resources import asset

K2 = 0.08  # Table 1's loading-feedback gain, for the whole schedule
STARTS = 4
CONFIG = SimConfig(duration=12.0, record_window=8.0, engine="mujoco")


def measure(values: dict[str, float], body_values: dict[str, float]) -> tuple[float, list[str]]:
    """Mean speed and footfall gaits of one knot over ``STARTS`` random starts."""
    base = B.default_body()
    body = B.variants([body_values] * STARTS, base)
    params = P.with_overrides(P.broadcast(P.TABLE1, STARTS),
                              {k: np.full(STARTS, v) for k, v in {**values, "load_feedback_gain": K2}.items()})
    rollout = simulate(params, seeds=np.arange(STARTS, dtype=np.uint32) + 5000, body=body, config=CONFIG)
    a = analyze_rollout(rollout, base)
    ok = ~(rollout.fell | rollout.diverged)
    return float(np.mean(a.speed[ok])) if ok.any() else float("nan"), a.gait.tolist()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("middle", help="best.toml of the middle knot's search")
    ap.add_argument("fast", help="best.toml of the fast knot's search")
    ap.add_argument("--out", default=str(asset("speed_schedule_gallop.toml")))
    args = ap.parse_args()
    table1 = {n: float(getattr(P.TABLE1, n)) for n in SPEED_PARAMETERS}
    slow = {n: float(v) for n, v in default_schedule().params_at(0.3).items()}
    found, body_values = [], None
    for path in (args.middle, args.fast):
        model, body = read_params(path)
        if body_values is not None and body != body_values:
            raise SystemExit(f"{path}: a different body from the other knot's search")
        body_values = body
        found.append({n: float(model.get(n, table1[n])) for n in SPEED_PARAMETERS})
    knots = []
    for values in (slow, found[0], table1, found[1]):
        speed, gaits = measure(values, body_values)
        command = TABLE1_SPEED if values is table1 else round(speed, 2)
        knots.append((command, speed, values))
        print(f"knot {command} m/s: measured {speed:.3f} m/s, {gaits}", flush=True)
    schedule = SpeedSchedule(
        speeds=tuple(k[0] for k in knots),
        values={n: tuple(k[2][n] for k in knots) for n in SPEED_PARAMETERS},
        measured=tuple(k[1] for k in knots),
        body=body_values,
    ).validate()
    header = (
        "# quadgait speed schedule of the gallop body (docs/gallery.md): command speed (m/s) -> the seven\n"
        "# speed parameters of seed section 4. Written by experiments/gallop_schedule.py; found at k2 = 0.08\n"
        "# (Table 1's), with every parameter moving only in its seed direction between knots (none departs).\n"
        "# [body]: the body it was found on; a speed axis or `run --speed` with this schedule uses it.\n"
        f"# measured_speed: mean forward speed over {STARTS} random starts, MuJoCo C, 12 s (last 8 s), k2 = 0.08.\n"
        "# Use: quadgait sweep --schedule speed_schedule_gallop.toml --axis speed=0.33:1.58:12 --set k2=0.08\n"
        "#      --engine mujoco --duration 12 --window 8 --out runs/gallop_schedule\n"
    )
    Path(args.out).write_text(header + tomli_w.dumps(schedule.to_toml()))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
