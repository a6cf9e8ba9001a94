"""The constant path with and without the profile hook (issue 14): MuJoCo C's run now vs before profiles.

The module as it was before profiles is loaded beside the current one, and both run the same
batch in alternating rounds; so does the current one with a speed profile. Prints the medians,
their ratios, and whether the constant path's recordings are bit-identical.

Usage: git show df8499b:quadgait/mujoco_engine.py > /tmp/me_old.py && python experiments/profile_cost.py [B]
"""

from __future__ import annotations

import importlib.util
import sys
import time

import numpy as np

import quadgait.engines.mujoco_c as new
from quadgait import body as bodies
from quadgait.engines.simulate import SimConfig
from quadgait.inputs.schedule import default_schedule
from quadgait.model import params as P
from quadgait.workflows import ramp as rp


def main() -> None:
    spec = importlib.util.spec_from_file_location("quadgait._mujoco_engine_before", "/tmp/me_old.py")
    old = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = old
    spec.loader.exec_module(old)
    size = int(sys.argv[1]) if len(sys.argv) > 1 else 64
    body = bodies.default_body()
    config = SimConfig(duration=3.0, record_window=1.0, engine="mujoco").validate(body)
    p = P.broadcast(P.TABLE1, size)
    seeds = np.arange(size, dtype=np.uint32)
    home = np.broadcast_to(body.home_qpos, (size, body.home_qpos.shape[0]))
    t, v, u = rp.ramp_knots(rp.RampSettings(speed_low=0.3, speed_high=1.2, ramp_time=1.0, hold=0.5))
    profile = rp.speed_profile(np.repeat(t, size, 0), np.repeat(v, size, 0), np.repeat(u, size, 0),
                               default_schedule())
    runs = {
        "before": lambda: old.run(body, config, p, seeds, {}, home),
        "now": lambda: new.run(body, config, p, seeds, {}, home),
        "now+profile": lambda: new.run(body, config, p, seeds, {}, home, profile=profile),
    }
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(5):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    same = all(np.array_equal(x, y) for x, y in zip(runs["before"]()[0], runs["now"]()[0]))
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(f"B={size}, 3 s: median of 5 alternating rounds: " + ", ".join(f"{k} {v:.2f} s" for k, v in med.items()))
    print(f"now/before {med['now'] / med['before']:.3f}; now+profile/now {med['now+profile'] / med['now']:.3f}; "
          f"bit-identical: {same}")


if __name__ == "__main__":
    main()
