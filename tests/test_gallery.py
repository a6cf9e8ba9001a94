"""Guards for the gait gallery (quadgait/assets/gaits/*.toml, on the bundled body, and gaits/gallop_body/*.toml,
the gallery before 0.6 on the gallop body): each file shows its gait with its own [meta]."""

import tomllib

import numpy as np
import pytest

from quadgait import body as B
from quadgait.analysis.gait import GAIT_NAMES
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.inputs.paramfile import read_params
from quadgait.model import params as P
from quadgait.resources import asset, bundled

GALLERY = bundled("gaits") + bundled("gaits/gallop_body")
IDS = [f"{p.parent.name}/{p.stem}" if p.parent.name == "gallop_body" else p.stem for p in GALLERY]


def test_the_gallery_is_there():
    assert GALLERY, "quadgait/assets/gaits holds no gallery file"


@pytest.mark.parametrize("path", GALLERY, ids=IDS)
def test_quadgait_run_with_only_the_gallery_file_shows_its_gait(path, capsys):
    """``quadgait run --params gaits/<g>.toml`` with no other option applies the file's [meta] (seed,
    engine, duration, window) and shows gait <g>; the printout names the body and where each setting came from."""
    import json

    from quadgait.cli import main

    doc = tomllib.loads(path.read_text())
    meta = doc["meta"]
    name = str(path.relative_to(asset()))  # gaits/<g>.toml or gaits/gallop_body/<g>.toml
    assert meta["gait"] == path.stem and path.stem in GAIT_NAMES
    with pytest.raises(SystemExit) as stop:
        main(["run", "--params", name, "--json"])
    assert stop.value.code in (0, None)
    row = json.loads(capsys.readouterr().out)
    assert row["gait"] == path.stem
    assert row["seed"] == meta["seed"] and row["provenance"]["settings"]["engine"] == meta["engine"]
    assert row["settings_from"]["seed"] == f"{name} [meta]"
    if doc.get("body"):  # the gallop body's files name that body; the bundled body's gallery names none
        assert row["body"].startswith("the bundled body with ")
    else:
        assert row["body"] == "the bundled body" and path.parent.name == "gaits"


def test_the_command_line_overrides_a_files_meta(capsys):
    """--seed and --duration given on the command line win over [meta]; the others still come from it."""
    import json

    from quadgait.cli import main

    with pytest.raises(SystemExit):
        main(["run", "--params", "gaits/trot.toml", "--seed", "5", "--duration", "3", "--json"])
    row = json.loads(capsys.readouterr().out)
    assert row["seed"] == 5 and row["settings_from"]["seed"] == "command line"
    assert row["settings_from"]["duration"] == "command line" and row["settings_from"]["engine"] == "gaits/trot.toml [meta]"
    assert row["settings_from"]["start"] == "default"
    assert row["settings_from"]["window"] == "default"  # the file's 8 s window does not fit in 3 s


def test_the_gallop_schedule_is_on_the_gallery_body_and_its_knots_run():
    """quadgait/assets/speed_schedule_gallop.toml: Table 1 at 1.1 m/s, the gallop body's gallery's body, every knot runs 3 s."""
    from quadgait.inputs.schedule import TABLE1_SPEED, load_schedule

    schedule = load_schedule("speed_schedule_gallop.toml")  # found among the bundled files
    _, trot_body = read_params(asset("gaits", "gallop_body", "trot.toml"))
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
