"""Resumable batched sweeps: a design of parameter sets, run in fixed-shape chunks, stored as Parquet.

A sweep is a :class:`SweepSpec` (axes, fixed overrides, sampling, simulation settings,
chunk size). :func:`design` turns it into a table of parameter sets (a full grid, or
random / Latin-hypercube samples), each with its own CPG start seed. The sets run in
chunks of exactly ``chunk`` sets (the last one padded), so one compiled function serves
the whole sweep and a set's numbers depend only on the spec, never on how often the
sweep was interrupted.

Output directory::

    _manifest.json          settings, their hash, package version, model hash
    chunk-00000.parquet     one file per finished chunk, written atomically
    chunk-00001.parquet     (temporary name first, then renamed)
    _plots/                 heatmap / profile pictures

``pandas.read_parquet(out_dir)`` loads the whole table (files starting with ``_`` or
``.`` are ignored by Parquet readers); :func:`load` also sorts it by ``set_id``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import shutil
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from quadgait import _choices, devices
from quadgait._version import __version__
from quadgait.body import BODY_PARAMETERS, Body, default_body, variants
from quadgait.body import load as load_body
from quadgait.engines.simulate import SimConfig, simulate
from quadgait.config import DEFAULTS
from quadgait.errors import ParameterError, QuadgaitError
from quadgait.model.params import (
    PARAMETER_INFO,
    TABLE1,
    Params,
    broadcast,
    resolve_name,
    with_overrides,
)
from quadgait.parsing import number, span
from quadgait.resources import asset

__all__ = [
    "Axis",
    "SweepSpec",
    "SweepError",
    "parse_axis",
    "design",
    "run_chunk",
    "run_sweep",
    "read_sweep",
    "read_manifest",
    "spec_from_file",
    "MANIFEST",
]

MANIFEST = "_manifest.json"
DEMO_SWEEP = asset("demo_sweep.toml")
PLOTS = "_plots"
SAMPLINGS = _choices.SAMPLINGS
_CHUNK_RE = re.compile(r"^chunk-(\d{5,})\.parquet$")
MAX_CHUNK = 4096


class SweepError(QuadgaitError):
    """A sweep's settings or output directory are unusable."""


# --- axes ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept quantity: a model parameter (by field name) or a body parameter.

    ``values`` are the grid values; ``low``/``high`` the range used by random and
    Latin-hypercube sampling (``choices`` when the axis was given as a list).
    """

    column: str  # model field name or body parameter name
    kind: str  # "model", "body", "command" (the speed command of the speed schedule) or "ramp" (quadgait.workflows.ramp)
    values: tuple[float, ...] | None  # None: a range without a count (sampling only)
    low: float
    high: float
    listed: bool = False  # given as a list of values: sampling picks among them

    @property
    def label(self) -> str:
        if self.kind == "model":
            return f"{PARAMETER_INFO[self.column].symbol} ({self.column})"
        return self.column

    def to_json(self) -> dict[str, Any]:
        return {
            "column": self.column,
            "kind": self.kind,
            "values": list(self.values) if self.values is not None else None,
            "low": self.low,
            "high": self.high,
            "listed": self.listed,
        }


SPEED_AXIS_NAMES = ("speed", "speed_command")


RAMP_AXIS_NAMES = ("ramp_time", "hold", "speed_low", "speed_high")  # per-set ramp axes (quadgait.workflows.ramp)


def _column(name: str) -> tuple[str, str]:
    key = name.strip()
    if key in SPEED_AXIS_NAMES:
        return "speed_command", "command"
    if key in RAMP_AXIS_NAMES:
        return key, "ramp"
    if key in BODY_PARAMETERS:
        return key, "body"
    try:
        return resolve_name(key), "model"
    except ParameterError:
        known = ", ".join([*(f"{i.symbol}" for i in PARAMETER_INFO.values()), *BODY_PARAMETERS, "speed"])
        raise SweepError(f"unknown parameter {name!r} in axis; known: {known}") from None


def parse_axis(text: str | tuple[str, Any]) -> Axis:
    """An axis from ``name=lo:hi:n`` (n values, ends included), ``name=a,b,c``, ``name=lo:hi`` (sampling only) or ``name=v``.

    A pair ``(name, value)`` from a sweep file takes a string of the same forms or a list
    of numbers.
    """
    if isinstance(text, tuple):
        name, value = text
        spec = ",".join(str(v) for v in value) if isinstance(value, (list, tuple)) else str(value)
        shown = f"{name}={spec}"
    else:
        if "=" not in text:
            raise SweepError(f"axis {text!r}: expected name=lo:hi:n or name=v1,v2,...")
        name, _, spec = text.partition("=")
        shown = text
    column, kind = _column(name)
    spec = spec.strip()
    if not spec:
        raise SweepError(f"axis {shown!r} has no values")
    if ":" in spec:
        low, high, *count = span(spec, f"axis {shown!r}", "a range is lo:hi:n (or lo:hi for sampling)", SweepError,
                                 counts=(2, 3))
        if not count:
            return Axis(column, kind, None, low, high)
        values = tuple(float(v) for v in np.linspace(low, high, count[0]))
        return Axis(column, kind, values, low, high)
    items = [p for p in (s.strip() for s in spec.split(",")) if p]
    if not items:
        raise SweepError(f"axis {shown!r} has no values")
    values = tuple(number(p, f"axis {shown!r}", SweepError) for p in items)
    if len(set(values)) != len(values):
        raise SweepError(f"axis {shown!r} repeats a value")
    return Axis(column, kind, values, min(values), max(values), listed=True)


# --- spec ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """Everything that determines a sweep's numbers (hashed into the manifest)."""

    axes: tuple[Axis, ...]
    overrides: tuple[tuple[str, float], ...] = ()  # fixed model parameters (field, value)
    body_overrides: tuple[tuple[str, float], ...] = ()  # fixed body parameters
    sampling: str = "grid"  # "grid", "random" or "lhs"
    samples: int | None = None  # number of sets for random / lhs
    seed: int = 0  # sampling and CPG start seeds
    replicates: int = 1  # CPG start seeds per parameter combination
    duration: float = DEFAULTS.duration
    window: float = DEFAULTS.record_window
    interval: float = DEFAULTS.record_interval
    start: str = DEFAULTS.start
    load_signal: str = DEFAULTS.load_signal
    dt: float | None = None
    engine: str = DEFAULTS.engine  # physics engine (quadgait.engines.simulate.ENGINES)
    swing_rule: str = DEFAULTS.swing_rule  # quadgait.model.cpg.SWING_RULES
    chunk: int | None = None  # sets per batch; None: chosen from the number of sets
    model: str | None = None  # MJCF path; None: the bundled body
    schedule: str | None = None  # speed schedule TOML for a speed axis; None: the bundled one
    ramp: Any = None  # quadgait.workflows.ramp.RampSettings: every set is a ramp, its table one row per window

    def config(self) -> SimConfig:
        return SimConfig(
            duration=self.duration,
            record_window=self.window,
            record_interval=self.interval,
            start=self.start,
            load_signal=self.load_signal,
            dt=self.dt,
            engine=self.engine,
            swing_rule=self.swing_rule,
        )

    def body(self) -> Body:
        return load_body(self.model) if self.model else default_body()

    def speed_schedule(self):
        from quadgait.inputs.schedule import default_schedule, load_schedule

        return load_schedule(self.schedule) if self.schedule else default_schedule()

    def uses_schedule(self) -> bool:
        return self.ramp is not None or any(a.kind == "command" for a in self.axes)

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        if self.ramp is None:
            del d["ramp"]  # a plain sweep's settings (and hash) as before ramps existed
        d["axes"] = [a.to_json() for a in self.axes]
        d["overrides"] = dict(self.overrides)
        d["body_overrides"] = dict(self.body_overrides)
        return d

    def resolved(self) -> SweepSpec:
        """The spec with the chunk size fixed (it changes the batch shape, hence the numbers)."""
        if self.chunk is not None:
            return self
        return dataclasses.replace(self, chunk=default_chunk(n_sets(self)))

    def digest(self, body: Body) -> str:
        """sha256 over the resolved settings, the model's hash, the package version and the device count."""
        payload = {"spec": self.resolved().to_json(), "model_sha256": body.xml_hash, "quadgait": __version__}
        # The per-device shape changes MJX's numbers (quadgait.devices); MuJoCo C's do not depend on the split.
        if devices.count() > 1 and self.engine == "mjx":
            payload["devices"] = devices.count()
            payload["device_batch_max"] = devices.DEVICE_BATCH_MAX
        if self.uses_schedule():
            payload["schedule"] = self.speed_schedule().to_toml()
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def default_chunk(n: int, largest: int | None = None) -> int:
    """Sets per chunk: at most ``largest``, split evenly, a multiple of 8.

    ``largest`` defaults to :func:`quadgait.devices.preferred_batch`: 256 on 2 cores, run
    as 4 calls of 2 x 32 (the fastest part, :mod:`quadgait.devices`); on one device 64 ran
    about as fast as 256.
    """
    if largest is None:
        largest = devices.preferred_batch()
    chunks = max(1, math.ceil(n / largest))
    return min(largest, max(8, 8 * math.ceil(math.ceil(n / chunks) / 8)))


def n_sets(spec: SweepSpec) -> int:
    if spec.sampling == "grid":
        return math.prod(len(a.values or ()) for a in spec.axes) * spec.replicates
    return int(spec.samples or 0) * spec.replicates


def validate_spec(spec: SweepSpec) -> SweepSpec:
    """Refuse a bad spec with one clear message; returns the resolved spec."""
    if not spec.axes and spec.ramp is None:  # (a ramp alone, with its replicates, is a sweep)
        raise SweepError("a sweep needs at least one --axis")
    columns = [a.column for a in spec.axes]
    if len(set(columns)) != len(columns):
        raise SweepError("an axis is given twice")
    fixed = {c for c, _ in spec.overrides} | {c for c, _ in spec.body_overrides}
    both = fixed & set(columns)
    if both:
        raise SweepError(f"{sorted(both)[0]} is both an axis and a fixed --set value")
    kinds = {a.kind for a in spec.axes}
    if spec.ramp is None and "ramp" in kinds:
        raise SweepError(f"{next(a.column for a in spec.axes if a.kind == 'ramp')} is an axis of a ramp (quadgait ramp)")
    if spec.ramp is not None and "command" in kinds:
        raise SweepError("a ramp sets the speed command itself; give its range with --speed, not a speed axis")
    if spec.uses_schedule():
        from quadgait.inputs.schedule import SPEED_PARAMETERS

        fixed_speed = sorted(fixed & set(SPEED_PARAMETERS)) + sorted(set(columns) & set(SPEED_PARAMETERS))
        if fixed_speed:
            raise SweepError(f"{fixed_speed[0]} is set by the speed axis (the speed schedule); do not also set or sweep it")
    if spec.sampling not in SAMPLINGS:
        raise SweepError(f"sampling must be one of {', '.join(SAMPLINGS)}, got {spec.sampling!r}")
    if spec.sampling == "grid":
        if spec.samples is not None:
            raise SweepError("--samples needs --sampling random or lhs")
        for a in spec.axes:
            if a.values is None:
                raise SweepError(f"axis {a.column}={a.low}:{a.high} needs a count (lo:hi:n) for a grid")
    else:
        if spec.samples is None or spec.samples < 1:
            raise SweepError(f"--sampling {spec.sampling} needs --samples N (N >= 1)")
    if spec.replicates < 1:
        raise SweepError("--replicates must be at least 1")
    if not (0 <= spec.seed < 2**32):
        raise SweepError(f"--seed must be in [0, 2**32), got {spec.seed}")
    if spec.chunk is not None and not (1 <= spec.chunk <= MAX_CHUNK):
        raise SweepError(f"--chunk must be in [1, {MAX_CHUNK}], got {spec.chunk}")
    if n_sets(spec) < 1:
        raise SweepError("the sweep has no parameter sets")
    return with_schedule_body(spec).resolved()


def with_schedule_body(spec: SweepSpec) -> SweepSpec:
    """The spec with the speed schedule's body ([body] of its file) among the fixed body values,
    and its other model values ([params]: the one k2 it was found with) among the fixed ones.

    A schedule is found on one body with one k2; a speed axis runs it so. Values the sweep
    sets itself (a fixed ``--set`` or an axis) win; the merged values are in the manifest.
    """
    if not spec.uses_schedule():
        return spec
    schedule = spec.speed_schedule()
    if not schedule.body and not schedule.params:
        return spec
    axes = {a.column for a in spec.axes}
    body = {**{k: v for k, v in schedule.body.items() if k not in axes}, **dict(spec.body_overrides)}
    model = {**{k: v for k, v in schedule.params.items() if k not in axes}, **dict(spec.overrides)}
    return dataclasses.replace(spec, body_overrides=tuple(sorted(body.items())), overrides=tuple(sorted(model.items())))


# --- design ----------------------------------------------------------------------------


def design(spec: SweepSpec):
    """The table of parameter sets: one row per set, columns = axes + ``seed``, index ``set_id``.

    Grid: the Cartesian product of the axes (last axis fastest), each combination
    ``replicates`` times. Random / LHS: ``samples`` points (uniform in [low, high], or
    picked among the listed values), each ``replicates`` times. Every set gets its own
    CPG start seed from ``numpy.random.SeedSequence(spec.seed)``.
    """
    import itertools

    import pandas as pd

    spec = validate_spec(spec)
    cols = [a.column for a in spec.axes]
    if spec.sampling == "grid":
        points = np.asarray(list(itertools.product(*(a.values for a in spec.axes))), np.float64)
    else:
        rng = np.random.default_rng(spec.seed)
        d, n = len(spec.axes), int(spec.samples)
        if spec.sampling == "lhs":
            from scipy.stats import qmc

            unit = qmc.LatinHypercube(d=d, seed=rng).random(n)
        else:
            unit = rng.random((n, d))
        points = np.empty((n, d))
        for j, a in enumerate(spec.axes):
            if a.listed:
                choices = np.asarray(a.values)
                points[:, j] = choices[np.minimum((unit[:, j] * len(choices)).astype(int), len(choices) - 1)]
            else:
                points[:, j] = a.low + unit[:, j] * (a.high - a.low)
    points = np.repeat(points, spec.replicates, axis=0)
    frame = pd.DataFrame(points, columns=cols)
    frame["replicate"] = np.tile(np.arange(spec.replicates), len(frame) // spec.replicates)
    frame["seed"] = np.random.SeedSequence(spec.seed).generate_state(len(frame)).astype(np.int64)
    frame.index.name = "set_id"
    return frame


def _chunk_inputs(spec: SweepSpec, sets, body: Body) -> tuple[Params, np.ndarray, Any]:
    """Params [chunk], seeds [chunk] and the body (or body variants) for a block of sets, padded."""
    n = len(sets)
    size = int(spec.chunk)
    pad = np.minimum(np.arange(size), n - 1)  # repeat the last set into the padding
    model_cols = _model_columns(spec, sets)
    model_cols = {k: v[pad] for k, v in model_cols.items()}
    base = with_overrides(TABLE1, dict(spec.overrides))
    params = with_overrides(broadcast(base, size), model_cols)
    seeds = sets["seed"].to_numpy()[pad].astype(np.uint32)
    body_axes = [a.column for a in spec.axes if a.kind == "body"]
    if body_axes or spec.body_overrides:
        fixed = dict(spec.body_overrides)
        rows = [{**fixed, **{c: float(sets[c].to_numpy()[i]) for c in body_axes}} for i in pad]
        target = variants(rows, body)
    else:
        target = body
    return params, seeds, target


def _model_columns(spec: SweepSpec, sets) -> dict[str, np.ndarray]:
    """Model parameter values of the sets: swept ones, and the seven from the speed schedule."""
    cols = {a.column: sets[a.column].to_numpy() for a in spec.axes if a.kind == "model"}
    if "speed_command" in sets:
        cols.update(spec.speed_schedule().params_at(sets["speed_command"].to_numpy()))
    return cols


def check_design(spec: SweepSpec, sets, body: Body) -> None:
    """Validate every set's parameters and body values before anything runs or is written."""
    from quadgait.engines.simulate import check_pd_stability

    model_cols = _model_columns(spec, sets)
    base = with_overrides(TABLE1, dict(spec.overrides))
    params = with_overrides(broadcast(base, len(sets)), model_cols).validate()
    body_cols = [a.column for a in spec.axes if a.kind == "body"]
    for name in body_cols:
        values = sets[name].to_numpy()
        bad = values[~(np.isfinite(values) & (values > 0))]
        if bad.size:
            raise ParameterError(f"body parameter {name} must be > 0, got {bad[0]}")
    for name, value in spec.body_overrides:
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"body parameter {name} must be > 0, got {value}")
    config = spec.config().validate(body)
    if not body_cols and not spec.body_overrides:  # (with body variants, each chunk checks its own bodies)
        check_pd_stability(broadcast(params), body, config)


def run_chunk(spec: SweepSpec, sets, body: Body | None = None):
    """Simulate one block of sets (at most ``spec.chunk``) and return its result rows.

    A pure function of the spec and the sets: the same block gives the same table,
    whichever process runs it. Rows keep ``set_id``; padding is dropped.
    """
    from quadgait.analysis.summary import to_frame

    spec = spec.resolved()
    body = body or spec.body()
    if len(sets) > spec.chunk:
        raise SweepError(f"a chunk holds at most {spec.chunk} sets, got {len(sets)}")
    if spec.ramp is not None:  # one row per analysis window: RampSettings.run_chunk (quadgait.workflows.ramp)
        return spec.ramp.run_chunk(spec, sets, body)
    params, seeds, target = _chunk_inputs(spec, sets, body)
    rollout = simulate(params, seeds=seeds, body=target, config=spec.config())
    table = to_frame(rollout, body).iloc[: len(sets)].copy()
    table.insert(0, "set_id", sets.index.to_numpy().astype(np.int64))
    table.insert(1, "replicate", sets["replicate"].to_numpy().astype(np.int64))
    for a in spec.axes:
        if a.kind in ("body", "command"):
            table[a.column] = sets[a.column].to_numpy()
    table.attrs["env_steps"] = rollout.env_steps * len(sets) // spec.chunk
    table.attrs["wall_s"] = rollout.wall_time
    return table.reset_index(drop=True)


# --- output ----------------------------------------------------------------------------


def chunk_path(out: Path, index: int) -> Path:
    return out / f"chunk-{index:05d}.parquet"


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Write to a hidden temporary name beside ``path``, fsync, then rename over it."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_chunk(out: Path, index: int, table) -> Path:
    path = chunk_path(out, index)
    write_atomic(path, lambda p: table.to_parquet(p, index=False))
    return path


def read_manifest(out: str | Path) -> dict[str, Any]:
    path = Path(out) / MANIFEST
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"{str(out)!r} holds no sweep (no {MANIFEST})") from None
    except (OSError, json.JSONDecodeError) as e:
        raise SweepError(f"cannot read {str(path)!r}: {e}") from None


def finished_chunks(out: Path) -> set[int]:
    return {int(m.group(1)) for p in out.iterdir() if (m := _CHUNK_RE.match(p.name))} if out.exists() else set()


def manifest(spec: SweepSpec, body: Body, total: int) -> dict[str, Any]:
    from quadgait.analysis.summary import provenance

    spec = spec.resolved()
    return {
        "kind": "quadgait-sweep",
        "sweep_sha256": spec.digest(body),
        "spec": spec.to_json(),
        "n_sets": total,
        "chunk": spec.chunk,
        "n_chunks": math.ceil(total / spec.chunk),
        "provenance": provenance(body, spec.config()),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def prepare_output(out: Path, spec: SweepSpec, body: Body, overwrite: bool) -> set[int]:
    """Create or check the output directory; returns the chunks already finished (resume)."""
    digest = spec.digest(body)
    if out.exists() and not out.is_dir():
        raise SweepError(f"output {str(out)!r} is a file, not a directory")
    if (out / MANIFEST).exists():
        old = read_manifest(out)
        if old.get("sweep_sha256") != digest:
            if not overwrite:
                raise SweepError(
                    f"{str(out)!r} holds a different sweep (settings hash {str(old.get('sweep_sha256'))[:12]}, "
                    f"this one {digest[:12]}); use --overwrite or another --out"
                )
            clear_output(out)
        elif overwrite:
            clear_output(out)
    elif out.exists() and any(_CHUNK_RE.match(p.name) for p in out.iterdir()):
        if not overwrite:
            raise SweepError(f"{str(out)!r} holds chunk files but no {MANIFEST}; use --overwrite or another --out")
        clear_output(out)
    ensure_writable_dir(out)
    for stale in out.glob(".chunk-*.tmp"):  # left by a kill during a write
        stale.unlink()
    return finished_chunks(out)


def ensure_writable_dir(out: Path, error: type[QuadgaitError] = SweepError) -> None:
    """Create ``out`` (with parents) and prove it writable with a probe file, else ``error``."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise error(f"cannot write to output directory {str(out)!r}: {e.strerror}") from None


def clear_output(out: Path) -> None:
    """Remove a sweep's own files (chunks, manifest, plots, temporaries) and nothing else."""
    for p in out.iterdir():
        if _CHUNK_RE.match(p.name) or p.name == MANIFEST or (p.name.startswith((".chunk-", f".{MANIFEST}")) and p.name.endswith(".tmp")):
            p.unlink()
    if (out / PLOTS).is_dir():
        shutil.rmtree(out / PLOTS)


def read_sweep(out: str | Path):
    """The whole result table of a sweep directory, sorted by ``set_id``."""
    import pandas as pd

    out = Path(out)
    read_manifest(out)
    if not finished_chunks(out):
        raise SweepError(f"{str(out)!r} has no finished chunk yet")
    return pd.read_parquet(out).sort_values("set_id", kind="stable").reset_index(drop=True)


@dataclasses.dataclass(frozen=True)
class SweepReport:
    """What one call of :func:`run_sweep` did."""

    out: Path
    n_sets: int
    n_chunks: int
    chunks_run: int
    chunks_skipped: int
    sets_run: int
    env_steps: int
    wall_s: float

    @property
    def sets_per_s(self) -> float:
        return self.sets_run / self.wall_s if self.wall_s > 0 else float("nan")

    @property
    def env_steps_per_s(self) -> float:
        return self.env_steps / self.wall_s if self.wall_s > 0 else float("nan")


ChunkMap = Callable[[SweepSpec, list[tuple[int, Any]], Body], Iterable[tuple[int, Any]]]


def map_chunks_locally(spec: SweepSpec, blocks: list[tuple[int, Any]], body: Body) -> Iterator[tuple[int, Any]]:
    """Run chunks one after the other in this process: yields ``(index, table)``."""
    for k, block in blocks:
        yield k, run_chunk(spec, block, body)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    run: Callable[[SweepSpec, Any, Body], Any] | None = None,
    map_chunks: ChunkMap | None = None,
) -> SweepReport:
    """Run (or resume) a sweep into ``out``.

    Everything is checked before anything is written. Chunks already in ``out`` (same
    settings hash) are skipped, so rerunning after an interruption continues where it
    stopped. ``progress(n)`` is called with the number of sets finished by each chunk;
    ``on_start(total, done)`` once before the first chunk. ``run`` replaces
    :func:`run_chunk` for one chunk; ``map_chunks`` replaces the whole loop (it gets the
    pending ``(index, sets)`` blocks and yields ``(index, table)`` in any order, e.g.
    from a cluster: :mod:`quadgait.workflows.distributed`). Either way, this process writes every
    chunk file, atomically, as its table arrives.
    """
    spec = validate_spec(spec)
    body = spec.body()
    sets = design(spec)
    check_design(spec, sets, body)
    out = Path(out)
    done = prepare_output(out, spec, body, overwrite)
    total = len(sets)
    n_chunks = math.ceil(total / spec.chunk)
    done &= set(range(n_chunks))
    if not (out / MANIFEST).exists():
        write_atomic(out / MANIFEST, lambda p: p.write_text(json.dumps(manifest(spec, body, total), indent=2)))
    todo = [(k, _block(sets, spec.chunk, k)) for k in range(n_chunks) if k not in done]
    done_sets = sum(len(_block(sets, spec.chunk, k)) for k in done)
    if on_start:
        on_start(total, done_sets)
    if map_chunks is None:
        if run is not None:
            map_chunks = lambda sp, blocks, b: ((k, run(sp, blk, b)) for k, blk in blocks)  # noqa: E731
        else:
            map_chunks = map_chunks_locally
    sizes = {k: len(block) for k, block in todo}
    start = time.perf_counter()
    env_steps = sets_run = 0
    chunks = map_chunks(spec, todo, body)
    try:
        for k, table in chunks:
            if k not in sizes:
                raise SweepError(f"chunk {k} was not asked for")
            write_chunk(out, k, table)
            env_steps += int(table.attrs.get("env_steps", 0))
            sets_run += sizes.pop(k)
            if progress:
                progress(len(table))
    finally:
        getattr(chunks, "close", lambda: None)()  # lets a cluster map stop submitting at once
    if sizes:
        raise SweepError(f"{len(sizes)} chunk(s) did not return: {sorted(sizes)[:5]}")
    return SweepReport(
        out=out,
        n_sets=total,
        n_chunks=n_chunks,
        chunks_run=len(todo),
        chunks_skipped=len(done),
        sets_run=sets_run,
        env_steps=env_steps,
        wall_s=time.perf_counter() - start,
    )


def _block(sets, chunk: int, k: int):
    return sets.iloc[k * chunk : (k + 1) * chunk]


# --- sweep files -----------------------------------------------------------------------

_FILE_KEYS = {
    "duration", "window", "interval", "start", "load_signal", "swing_rule", "dt", "engine", "chunk", "samples",
    "sampling", "seed", "replicates", "model", "schedule",
}


def spec_from_file(path: str | Path) -> tuple[dict[str, Any], list[Axis], dict[str, float], dict[str, float]]:
    """(settings, axes, model overrides, body overrides) from a sweep TOML file.

    Format::

        duration = 4.0
        chunk = 64
        [axes]
        k2 = "0:0.12:13"
        s = [1.5, 1.7, 1.9]
        [set]
        T_r = 0.045
    """
    from quadgait.inputs.paramfile import read_toml

    p = Path(path)
    data = read_toml(p, "sweep file", SweepError)
    axes = data.pop("axes", {})
    fixed = data.pop("set", {})
    unknown = set(data) - _FILE_KEYS
    if unknown:
        raise SweepError(f"sweep file {str(p)!r}: unknown setting {sorted(unknown)[0]!r}")
    parsed = [parse_axis((k, v)) for k, v in axes.items()]
    model: dict[str, float] = {}
    body: dict[str, float] = {}
    for name, value in fixed.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SweepError(f"sweep file {str(p)!r}: [set] {name} must be a number")
        if name in BODY_PARAMETERS:
            body[name] = float(value)
        else:
            model[resolve_name(name)] = float(value)
    return data, parsed, model, body


def varied_axes(spec: SweepSpec) -> list[str]:
    return [a.column for a in spec.axes if a.values is None or len(a.values) > 1]
