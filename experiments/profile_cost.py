"""What a parameter profile costs per step on MuJoCo C, before and after a change to the engine loop.

The engine module as it was (a file written by ``git show REV:quadgait/engines/mujoco_c.py``) is
loaded beside the current one, and the same batch runs in alternating rounds: constant
parameters and a speed-ramp profile, in each module. Prints the medians, their ratios (the
profile's cost: profile / constant of the same module) and whether the two modules' recordings
are bit-identical.

Usage::

    git show 3d8a37c:quadgait/engines/mujoco_c.py > /tmp/mc_before.py
    python experiments/profile_cost.py /tmp/mc_before.py [B]

(docs/ramps.md, "What it costs", quotes its figures.)
"""

from __future__ import annotations

import importlib.util
import platform
import sys
import time

import numpy as np

import quadgait.engines.mujoco_c as new
from quadgait import body as bodies
from quadgait.engines.simulate import SimConfig
from quadgait.inputs.schedule import default_schedule
from quadgait.model import params as P
from quadgait.model.profile import Profile
from quadgait.workflows import ramp as rp


def main() -> None:
    spec = importlib.util.spec_from_file_location("quadgait._mujoco_c_before", sys.argv[1])
    old = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = old
    spec.loader.exec_module(old)
    size = int(sys.argv[2]) if len(sys.argv) > 2 else 64
    body = bodies.default_body()
    config = SimConfig(duration=3.0, record_window=1.0, engine="mujoco").validate(body)
    p = P.broadcast(P.TABLE1, size)
    seeds = np.arange(size, dtype=np.uint32)
    home = np.broadcast_to(body.home_qpos, (size, body.home_qpos.shape[0]))
    t, v, u = rp.ramp_knots(rp.RampSettings(speed_low=0.3, speed_high=1.2, ramp_time=1.0, hold=0.5))
    profile = rp.speed_profile(np.repeat(t, size, 0), np.repeat(v, size, 0), np.repeat(u, size, 0),
                               default_schedule())
    # The same values as the constant run through the profile machinery (not folded away): the
    # same physics, so the difference is the machinery's cost alone; the ramp also changes the gait.
    held = Profile(np.tile([0.0, 3.0], (size, 1)),
                   {k: np.repeat(np.asarray(getattr(p, k), float)[:, None], 2, axis=1) for k in profile.values})
    runs = {
        "before": lambda: old.run(body, config, p, seeds, {}, home),
        "before+held": lambda: old.run(body, config, p, seeds, {}, home, profile=held),
        "before+profile": lambda: old.run(body, config, p, seeds, {}, home, profile=profile),
        "now": lambda: new.run(body, config, p, seeds, {}, home),
        "now+held": lambda: new.run(body, config, p, seeds, {}, home, profile=held),
        "now+profile": lambda: new.run(body, config, p, seeds, {}, home, profile=profile),
    }
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(5):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    same = {arm: all(np.array_equal(x, y) for x, y in zip(runs[f"before{arm}"]()[0], runs[f"now{arm}"]()[0]))
            for arm in ("", "+held", "+profile")}
    same["held = constant"] = all(np.array_equal(x, y) for x, y in zip(runs["now+held"]()[0], runs["now"]()[0]))
    med = {k: float(np.median(v)) for k, v in times.items()}
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")),
               platform.processor())
    print(f"{cpu}; B={size}, 3 s: median of 5 alternating rounds: " + ", ".join(f"{k} {v:.2f} s" for k, v in med.items()))
    for arm in ("held", "profile"):
        print(f"{arm} / constant: before {med[f'before+{arm}'] / med['before']:.3f}, "
              f"now {med[f'now+{arm}'] / med['now']:.3f}")
    print(f"now / before: constant {med['now'] / med['before']:.3f}, held {med['now+held'] / med['before+held']:.3f}, "
          f"profile {med['now+profile'] / med['before+profile']:.3f}")
    print("bit-identical (before = now): " + ", ".join(f"{k or 'constant'} {v}" for k, v in same.items()))


if __name__ == "__main__":
    main()
