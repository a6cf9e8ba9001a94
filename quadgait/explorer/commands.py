"""The commands that reproduce what an explorer page shows: a set's ``quadgait run``, a ramp run's ``quadgait ramp``.

Everything a command carries comes from the run's manifest (its spec) and the set's own row: its varied
values, the run's fixed values, the seed, the duration, the window, the engine and the options the run set
(:func:`run_command`). A page stores the constant head and tail once (:func:`command_parts`) and each set's
own part (:func:`row_args`).
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Mapping
from typing import Any

from quadgait.explorer.modules import ExploreError, _defaults, _short, setting

__all__ = ["run_command", "command_parts", "row_args", "run_notes", "ramp_command"]


def _arg(v: Any) -> str:
    """A value as a command-line argument: the shortest decimal that reads back as the same float."""
    f = float(v)
    return str(int(f)) if f.is_integer() and abs(f) < 1e15 else repr(f)


def _settings_args(spec: Mapping[str, Any]) -> list[str]:
    """The run settings every ``quadgait run`` of a set repeats: duration, window, start, time step,
    load signal, swing rule, model and engine (the defaults left out, except duration, window, engine)."""
    args = ["--duration", _arg(spec["duration"]), "--window", _arg(spec["window"])]
    defaults = _defaults()
    if setting(spec, "start") != defaults.start:
        args += ["--start", spec["start"]]
    if spec.get("dt") is not None:
        args += ["--dt", _arg(spec["dt"])]
    if setting(spec, "load_signal") != defaults.load_signal:
        args += ["--load-signal", spec["load_signal"]]
    if setting(spec, "swing_rule") != defaults.swing_rule:
        args += ["--swing-rule", spec["swing_rule"]]
    if spec.get("model"):
        args += ["--model", str(spec["model"])]
    return args + ["--engine", setting(spec, "engine")]


def _varied_kinds(run: Any) -> list[tuple[str, str]]:
    """(column, kind) of what varies between a run's sets: kind "model", "body" or "command"."""
    if run.kind == "atlas":
        return [(v["column"], v["kind"]) for v in run.spec["vary"]]
    return [(a["column"], a["kind"]) for a in run.spec["axes"] if a["kind"] in ("model", "body", "command")]


def command_parts(run: Any) -> tuple[str, str]:
    """The constant head and tail of a set's ``quadgait run`` command: ``quadgait run`` and the fixed
    values and settings; :func:`row_args` is the part between them."""
    spec = run.spec
    tail: list[str] = []
    for name, value in sorted(spec.get("overrides", {}).items()):
        tail += ["--set", f"{_short(name)}={_arg(value)}"]
    for name, value in sorted(spec.get("body_overrides", {}).items()):
        tail += ["--set", f"{name}={_arg(value)}"]
    tail += _settings_args(spec)
    return "quadgait run", shlex.join(tail)


def row_args(run: Any, row: Mapping[str, Any]) -> str:
    """A set's own part of its ``quadgait run`` command: its varied values (``--set``, ``--speed`` with
    ``--schedule``) and ``--seed``."""
    args: list[str] = []
    speed = None
    for column, kind in _varied_kinds(run):
        if kind == "command":
            speed = row[column]
        elif kind == "model":
            args += ["--set", f"{_short(column)}={_arg(row[column])}"]
        else:
            args += ["--set", f"{column}={_arg(row[column])}"]
    if run.kind == "atlas" and "speed_command" in row and _finite(row.get("speed_command")):
        speed = row["speed_command"]  # a headline atlas's run: its command along the schedule
        if str(row.get("arm", "")) == "0":
            args += ["--set", "k2=0"]
    if speed is not None:
        args += ["--speed", _arg(speed)]
        if run.spec.get("schedule"):
            args += ["--schedule", str(run.spec["schedule"])]
    args += ["--seed", str(int(row["seed"]))]
    return shlex.join(args)


def _finite(v: Any) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def run_command(run: Any, row: Mapping[str, Any]) -> str:
    """The exact ``quadgait run`` command that reproduces one set of a sweep or one run of an atlas.

    Its varied values, the run's fixed values (``--set``), ``--seed``, ``--duration``, ``--window``,
    ``--engine`` and, where the run used them, ``--start``, ``--dt``, ``--load-signal``,
    ``--swing-rule``, ``--model``, ``--speed`` and ``--schedule``, all read from the manifest's spec.
    """
    if run.kind == "ramp":
        raise ExploreError("a ramp's set is reproduced by its ramp command (ramp_command), not quadgait run")
    head, tail = command_parts(run)
    return f"{head} {row_args(run, row)} {tail}"


def run_notes(run: Any) -> list[str]:
    """What the reproducing commands cannot carry, as sentences for the page."""
    notes = []
    spec = run.spec
    interval = _defaults().record_interval  # what quadgait run records at (it has no option for another)
    if float(setting(spec, "interval")) != interval:
        notes.append(f"this run recorded every {spec['interval']:g} s; quadgait run records every "
                     f"{interval:g} s, so its analysis may differ slightly")
    if setting(spec, "engine") == "mjx":
        notes.append("MJX (float32) runs a set alone in another batch shape than the run did: its numbers agree "
                     "to float32 rounding, and a set near a gait boundary may change gait; --engine mujoco runs "
                     "reproduce exactly")
    return notes


def ramp_command(run: Any) -> str:
    """The ``quadgait ramp`` command that reproduces a ramp directory's run (all its sets), into a new --out."""
    spec = run.spec
    ramp = spec["ramp"]
    args: list[str] = []
    if ramp.get("knots"):
        args += ["--profile", ",".join(f"{_arg(t)}:{_arg(v)}" for t, v in ramp["knots"])]
    else:
        args += ["--speed", f"{_arg(ramp['speed_low'])}:{_arg(ramp['speed_high'])}",
                 "--ramp-time", _arg(ramp["ramp_time"]), "--hold", _arg(ramp["hold"])]
    for name, a, b in ramp.get("param_ramps", ()):
        args += ["--ramp", f"{_short(name)}={_arg(a)}:{_arg(b)}"]
    for axis in spec["axes"]:
        name = "speed" if axis["kind"] == "command" else (
            _short(axis["column"]) if axis["kind"] == "model" else axis["column"])
        args += ["--axis", f"{name}={_axis_text(axis)}"]
    for name, value in sorted(spec.get("overrides", {}).items()):
        args += ["--set", f"{_short(name)}={_arg(value)}"]
    for name, value in sorted(spec.get("body_overrides", {}).items()):
        args += ["--set", f"{name}={_arg(value)}"]
    args += ["--replicates", str(spec["replicates"]), "--seed", str(spec["seed"]),
             "--window-length", _arg(ramp["window"]), "--hop", _arg(ramp["hop"]), "--persist", str(ramp["persist"])]
    for flag, key in (("--start", "start"), ("--load-signal", "load_signal"), ("--swing-rule", "swing_rule")):
        if setting(spec, key) != getattr(_defaults(), key):
            args += [flag, spec[key]]
    args += ["--engine", setting(spec, "engine")]
    if spec.get("schedule"):
        args += ["--schedule", str(spec["schedule"])]
    if spec.get("model"):
        args += ["--model", str(spec["model"])]
    args += ["--chunk", str(spec["chunk"]), "--out", f"{run.path.name}-again"]
    return "quadgait ramp " + shlex.join(args)


def _axis_text(axis: Mapping[str, Any]) -> str:
    """An axis as ``--axis`` reads it back: its listed values, ``lo:hi:n`` or ``lo:hi``."""
    values = axis.get("values")
    if axis.get("listed") or (values is not None and len(values) < 2):
        return ",".join(_arg(v) for v in values)
    if values is None:
        return f"{_arg(axis['low'])}:{_arg(axis['high'])}"
    return f"{_arg(axis['low'])}:{_arg(axis['high'])}:{len(values)}"
