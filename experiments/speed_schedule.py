"""Find the speed schedule's knots by search and write quadgait/assets/speed_schedule.toml.

Seed section 4 names seven speed parameters and the direction each moves as speed
rises, (a)-(e). Table 1 is the knot at 1.1 m/s. Going outwards from it, each knot is a
CMA-ES search (``quadgait.workflows.search``) for the target speed with a regular gait
(objective ``speed+regular``, worst of 2 CPG starts, k2 = 0.08), where every
parameter may move only in its direction, from the previous knot's value up to a
limit: so the schedule is monotone by construction.

Usage: python experiments/speed_schedule.py [--out quadgait/assets/speed_schedule.toml]
       [--generations 8] [--population 12] [--work runs/schedule]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import tomli_w

from quadgait.inputs.schedule import SPEED_PARAMETERS, TABLE1_SPEED, SpeedSchedule
from quadgait.model.params import PARAMETER_INFO, TABLE1
from quadgait.workflows import search as se

# How far each parameter may go: (slowest, fastest) value allowed.
LIMITS = {
    "descending_drive": (1.2, 3.0),
    "rise_time": (0.07, 0.025),
    "hip_target_stance": (-0.3, -1.2),
    "hip_kp_stance": (4.0, 20.0),
    "knee_kp_stance": (1500.0, 4000.0),
    "knee_target_swing": (0.1, 0.03),
    "knee_kp_swing": (1000.0, 4000.0),
}
FAST = (1.6, 2.0, 2.5)
SLOW = (0.7, 0.3)


def knot_search(target: float, previous: dict[str, float], faster: bool, args, work: Path) -> dict[str, float]:
    vary = []
    for name in SPEED_PARAMETERS:
        limit = LIMITS[name][1 if faster else 0]
        lo, hi = sorted((previous[name], limit))
        vary.append(se.Vary(name, "model", lo, hi))
    spec = se.SearchSpec(
        vary=tuple(vary), objective="speed+regular", gait_source="footfall", target=target,
        generations=args.generations,
        population=args.population, seeds=2, seed=int(target * 100), duration=args.duration,
        window=args.duration / 2, start_values=tuple(previous.items()),
    )
    t0 = time.perf_counter()
    report = se.run_search(spec, work / f"knot_{target:.2f}")
    print(f"knot {target} m/s: score {report.best_score:.3f} (start {report.start_score:.3f}), "
          f"{time.perf_counter() - t0:.0f} s", flush=True)
    return report.best


def measured_speeds(schedule: SpeedSchedule, seeds: int, duration: float) -> np.ndarray:
    from quadgait.engines.simulate import SimConfig, simulate
    from quadgait.model.params import broadcast, with_overrides

    k = len(schedule.speeds)
    values = schedule.params_at(np.repeat(schedule.speeds, seeds))
    p = with_overrides(broadcast(TABLE1, k * seeds), values)
    r = simulate(p, seeds=np.arange(k * seeds) + 1000, config=SimConfig(duration=duration, record_window=duration / 2))
    speed = np.where(r.fell | r.diverged, np.nan, r.speed())
    return np.nanmean(speed.reshape(k, seeds), axis=1)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="quadgait/assets/speed_schedule.toml")
    ap.add_argument("--work", default="runs/schedule")
    ap.add_argument("--generations", type=int, default=8)
    ap.add_argument("--population", type=int, default=12)
    ap.add_argument("--duration", type=float, default=6.0)
    args = ap.parse_args()
    work = Path(args.work)
    table1 = {n: float(getattr(TABLE1, n)) for n in SPEED_PARAMETERS}
    knots = {TABLE1_SPEED: table1}
    for group, faster in ((FAST, True), (SLOW, False)):
        previous = table1
        for target in group:
            previous = knot_search(target, previous, faster, args, work)
            knots[target] = previous
    speeds = sorted(knots)
    schedule = SpeedSchedule(tuple(speeds), {n: tuple(knots[s][n] for s in speeds) for n in SPEED_PARAMETERS})
    schedule.validate()
    measured = measured_speeds(schedule, seeds=4, duration=10.0)
    schedule = SpeedSchedule(schedule.speeds, schedule.values, tuple(float(m) for m in measured))
    doc = schedule.to_toml()
    header = (
        "# quadgait speed schedule: command speed (m/s) -> the seven speed parameters of seed section 4.\n"
        "# Written by experiments/speed_schedule.py (CMA-ES per knot, objective speed+regular on the footfall\n"
        "# gait, worst of 2 starts, k2 = 0.08, each parameter moving only in its seed direction from the previous knot).\n"
        "# measured_speed: mean forward speed over 4 random starts, 10 s (last 5 s), at that knot.\n"
        "# Names are the readable field names; symbols: "
        + ", ".join(f"{n} = {PARAMETER_INFO[n].symbol}" for n in SPEED_PARAMETERS) + "\n"
    )
    Path(args.out).write_text(header + tomli_w.dumps(doc))
    print(f"wrote {args.out}: knots {speeds}, measured {np.round(measured, 2).tolist()}")


if __name__ == "__main__":
    main()
