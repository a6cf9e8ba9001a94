"""Guards for the gait gallery (quadgait/assets/gaits/*.toml): each file loads and its set runs without falling."""

import tomllib

import numpy as np
import pytest

from quadgait import body as B
from quadgait.analysis.gait import GAIT_NAMES
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.inputs.paramfile import read_params
from quadgait.model import params as P
from quadgait.resources import asset, bundled

GALLERY = bundled("gaits")


def test_the_gallery_is_there():
    assert GALLERY, "quadgait/assets/gaits holds no gallery file"


@pytest.mark.parametrize("path", GALLERY, ids=[p.stem for p in GALLERY])
def test_a_gallery_file_loads_and_runs_3_s_without_falling(path):
    model, body_values = read_params(path)
    meta = tomllib.loads(path.read_text())["meta"]
    assert meta["gait"] == path.stem and path.stem in GAIT_NAMES
    assert isinstance(meta["seed"], int) and meta["engine"] == "mujoco"
    base = B.default_body()
    body = B.variants([body_values], base) if body_values else base
    params = P.from_mapping(model, P.TABLE1)
    r = simulate(params, seeds=meta["seed"], body=body,
                 config=SimConfig(duration=3.0, record_window=1.0, engine="mujoco"))
    assert not r.fell[0] and not r.diverged[0]
    assert np.isfinite(r.speed()[0]) and r.speed()[0] > 0.2


def test_the_gallop_schedule_is_on_the_gallery_body_and_its_knots_run():
    """quadgait/assets/speed_schedule_gallop.toml: Table 1 at 1.1 m/s, the gallery's body, every knot runs 3 s."""
    from quadgait.inputs.schedule import TABLE1_SPEED, load_schedule

    schedule = load_schedule("speed_schedule_gallop.toml")  # found among the bundled files
    _, trot_body = read_params(asset("gaits", "trot.toml"))
    assert dict(schedule.body) == trot_body
    assert schedule.departs is None and TABLE1_SPEED in schedule.speeds
    k = len(schedule.speeds)
    values = schedule.params_at(np.asarray(schedule.speeds))
    params = P.with_overrides(P.broadcast(P.TABLE1, k), {**values, "load_feedback_gain": np.full(k, 0.08)})
    body = B.variants([dict(schedule.body)] * k, B.default_body())
    r = simulate(params, seeds=np.arange(k), body=body,
                 config=SimConfig(duration=3.0, record_window=1.0, engine="mujoco"))
    assert not r.fell.any() and not r.diverged.any()
    assert np.all(np.diff(r.speed()) > 0)  # faster knots run faster
