"""Gradient-free parameter search over any model or body parameters: CMA-ES (pycma), or
OpenAI-ES with an optax optimiser (:class:`OpenAIES`) for many parameters.

Each generation, CMA-ES proposes a population of candidates; every candidate runs from
``seeds`` CPG starts, the whole population as one batch of the simulator (one compiled
shape for the whole search); an objective turns each run's gait analysis into a score
(lower is better), and the worst (or mean) over a candidate's starts is what CMA-ES
sees. The search works in the unit cube: each varied parameter ``name=lo:hi`` is
mapped linearly to [0, 1] with pycma's bound handling.

Output directory::

    _search.json          settings, their hash, package version, model hash
    history.parquet       one row per generation: best, mean, the best candidate's values
    state.pkl             the optimiser after the last finished generation (resume)
    best.toml             the best parameters so far, a file ``run``/``sweep --params`` read

Objectives are plain functions ``(table, target) -> scores`` of the gait-analysis
table of :func:`quadgait.analysis.summary.to_frame` (one row per run), registered in
:data:`OBJECTIVES`; a new one is a few lines. They read the gait from the columns
``gait`` and ``phase_spread``; :func:`score` with ``gait_source="cpg"`` hands them the
neural gait there instead (``cpg_gait``, ``cpg_phase_spread``), so every objective can
target either gait (:data:`GAIT_SOURCES`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import pickle
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadgait._version import __version__
from quadgait.analysis.gait import GAIT_SOURCES, source_columns
from quadgait.body import BODY_PARAMETERS, Body, current_value
from quadgait.errors import QuadgaitError
from quadgait.model.params import PARAMETER_INFO, TABLE1, resolve_name, with_overrides
from quadgait.workflows.sweep import (
    Axis,
    SweepSpec,
    ensure_writable_dir,
    run_chunk,
    write_atomic,
)

__all__ = [
    "Vary",
    "SearchSpec",
    "SearchError",
    "OBJECTIVES",
    "METHODS",
    "OpenAIES",
    "objective",
    "parse_objective",
    "score",
    "GAIT_SOURCES",
    "parse_vary",
    "run_search",
    "read_history",
]

FELL_PENALTY = 10.0  # a fall costs more than any standing or walking candidate can score
IRREGULAR_PENALTY = 1.0  # no named gait: worse than any regular gait at the wrong speed by < 1 m/s


class SearchError(QuadgaitError):
    """A search's settings or output directory are unusable."""


# --- objectives ------------------------------------------------------------------------

ObjectiveFn = Callable[[Any, Any], np.ndarray]
OBJECTIVES: dict[str, tuple[ObjectiveFn, str, bool]] = {}


def objective(name: str, doc: str, needs_target: bool):
    """Register an objective ``fn(table, target) -> scores`` (lower is better)."""

    def register(fn: ObjectiveFn) -> ObjectiveFn:
        OBJECTIVES[name] = (fn, doc, needs_target)
        return fn

    return register


def _fell(table) -> np.ndarray:
    return (table["fell"].to_numpy() | table["diverged"].to_numpy()).astype(float)


def _irregular(table) -> np.ndarray:
    return np.isin(table["gait"].to_numpy(), ["irregular", "standing"]).astype(float)


def _nan_to(x, value: float) -> np.ndarray:
    x = np.asarray(x, float)
    return np.where(np.isfinite(x), x, value)


@objective("speed", "reach --target m/s without falling: |speed - target| + 10 if fell", True)
def speed_objective(table, target) -> np.ndarray:
    speed = _nan_to(table["speed_mps"], 0.0)
    return np.abs(speed - float(target)) + FELL_PENALTY * _fell(table)


@objective(
    "gait",
    "hold the gait named by --target regularly: 1 if another gait, + phase spread, + 10 if fell",
    True,
)
def gait_objective(table, target) -> np.ndarray:
    from quadgait.analysis.gait import GAIT_NAMES

    if target not in GAIT_NAMES:
        raise SearchError(f"--target for the gait objective must be a gait name ({', '.join(GAIT_NAMES)})")
    wrong = (table["gait"].to_numpy() != target).astype(float)
    spread = _nan_to(table["phase_spread"], 1.0)
    return wrong + spread + FELL_PENALTY * _fell(table)


@objective(
    "cot",
    "lowest cost of transport at --target m/s: cot + 5 |speed - target| + 1 if irregular + 10 if fell",
    True,
)
def cot_objective(table, target) -> np.ndarray:
    speed = _nan_to(table["speed_mps"], 0.0)
    cot = _nan_to(table["cot"], 10.0)
    return cot + 5.0 * np.abs(speed - float(target)) + IRREGULAR_PENALTY * _irregular(table) + FELL_PENALTY * _fell(table)


@objective(
    "pattern",
    "aim at a gait or family (--target canter, gallop_transverse, walk, trot, canter_left, ...): the phases' "
    "circular distance to its region (quadgait.analysis.gait.TARGETS) + duty outside its range + phase spread + 10 if fell",
    True,
)
def pattern_objective(table, target) -> np.ndarray:
    from quadgait.analysis import gait

    phases = np.column_stack([np.zeros(len(table))] + [table[f"phase_{leg}"].to_numpy(float) for leg in gait.LEGS[1:]])
    duty = np.column_stack([table[f"duty_{leg}"].to_numpy(float) for leg in gait.LEGS])
    spread = _nan_to(table["phase_spread"], 1.0)
    return (gait.target_distance(phases, target) + gait.duty_distance(duty, target) + spread
            + FELL_PENALTY * _fell(table))


@objective("regular", "any named, regular gait: 1 if irregular or standing + phase spread + 10 if fell", False)
def regular_objective(table, target) -> np.ndarray:
    return _irregular(table) + _nan_to(table["phase_spread"], 1.0) + FELL_PENALTY * _fell(table)


@objective(
    "max_speed",
    "fastest stable speed: -speed + 1 if irregular + 10 if fell",
    False,
)
def max_speed_objective(table, target) -> np.ndarray:
    speed = _nan_to(table["speed_mps"], 0.0)
    return -speed + IRREGULAR_PENALTY * _irregular(table) + FELL_PENALTY * _fell(table)


# Objectives that score a candidate as a whole from runs of their own (not one score per run).
CANDIDATE_OBJECTIVES: dict[str, str] = {
    "headline": "the paper's whole headline along --schedule with one k2 (quadgait.workflows.headline): walks slow, trot at "
                "1.1 m/s, canters and gallops fast, and with k2 = 0 a trot everywhere; the sum of its constraints",
}


def parse_objective(text: str, target: Any = None) -> list[tuple[str, Any]]:
    """Components of an objective: ``"speed"``, ``"speed+regular"``, ``"speed:1.5+gait:trot"``.

    The score is the sum of the components'. A component's target is given after a colon,
    else ``target`` (``--target``) is used. ``"headline"`` (:data:`CANDIDATE_OBJECTIVES`)
    stands alone.
    """
    parts = [p.strip() for p in str(text).split("+")]
    if str(text).strip() in CANDIDATE_OBJECTIVES:
        return [(str(text).strip(), None)]
    whole = sorted({p.partition(":")[0] for p in parts} & set(CANDIDATE_OBJECTIVES))
    if whole:
        raise SearchError(f"the {whole[0]} objective scores a candidate as a whole; it cannot be summed with others")
    if not parts or any(not p for p in parts):
        raise SearchError(f"malformed objective {text!r}; e.g. speed, speed+regular, speed:1.5+gait:trot")
    out = []
    for p in parts:
        name, sep, own = p.partition(":")
        if name not in OBJECTIVES:
            raise SearchError(f"unknown objective {name!r}; known: {', '.join([*OBJECTIVES, *CANDIDATE_OBJECTIVES])}")
        t: Any = own if sep else target
        if OBJECTIVES[name][2]:
            if t is None or t == "":
                raise SearchError(f"the {name} objective needs --target (or {name}:TARGET)")
            if name in ("speed", "cot"):
                try:
                    t = float(t)
                except (TypeError, ValueError):
                    raise SearchError(f"target for {name} must be a speed in m/s, got {t!r}") from None
            if name == "pattern":
                from quadgait.analysis.gait import FAMILIES, TARGETS

                if t not in TARGETS and t not in FAMILIES:
                    known = ", ".join([*TARGETS, *FAMILIES])
                    raise SearchError(f"target for pattern must be a gait or family ({known}), got {t!r}")
            if name == "gait":
                from quadgait.analysis.gait import GAIT_NAMES

                if t not in GAIT_NAMES:
                    raise SearchError(
                        f"--target for the gait objective must be a gait name ({', '.join(GAIT_NAMES)}), got {t!r}"
                    )
        out.append((name, t))
    return out


def gait_view(table, gait_source: str = "footfall"):
    """The table with the chosen gait in the columns objectives read (``gait``,
    ``phase_spread``, ``phase_<leg>``, ``duty_<leg>``): itself for ``"footfall"``, a copy
    holding the CPG's columns there for ``"cpg"`` (:func:`quadgait.analysis.gait.source_columns`)."""
    try:
        columns = source_columns(gait_source)
    except ValueError as e:
        raise SearchError(str(e)) from None
    if gait_source == "footfall":
        return table
    if columns["gait"] not in table.columns:
        raise SearchError(f"the result table has no {columns['gait']!r} column for gait source {gait_source!r}")
    return table.assign(**{k: table[v] for k, v in columns.items() if v in table.columns})


def score(table, objective_text: str, target: Any = None, gait_source: str = "footfall") -> np.ndarray:
    """The summed score of an objective (see :func:`parse_objective`) for each row of a result
    table, reading the gait of ``gait_source`` (``"footfall"`` or ``"cpg"``)."""
    if str(objective_text).strip() in CANDIDATE_OBJECTIVES:
        raise SearchError(f"the {objective_text} objective scores candidates, not single runs (quadgait.workflows.headline)")
    view = gait_view(table, gait_source)
    return sum(OBJECTIVES[name][0](view, t) for name, t in parse_objective(objective_text, target))


# --- spec ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Vary:
    """One searched parameter with its bounds (model field or body parameter)."""

    column: str
    kind: str  # "model" | "body"
    low: float
    high: float


def parse_vary(text: str) -> Vary:
    """``name=lo:hi`` with a model parameter (either spelling) or a body parameter."""
    if "=" not in text:
        raise SearchError(f"--vary {text!r}: expected name=lo:hi")
    name, _, rng = text.partition("=")
    name = name.strip()
    if name in BODY_PARAMETERS:
        column, kind = name, "body"
    else:
        column, kind = resolve_name(name), "model"
    parts = rng.split(":")
    if len(parts) != 2:
        raise SearchError(f"--vary {text!r}: expected name=lo:hi")
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise SearchError(f"--vary {text!r}: bounds must be numbers") from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise SearchError(f"--vary {text!r}: bounds must be finite")
    if not low < high:
        raise SearchError(f"--vary {text!r}: lo must be below hi")
    return Vary(column, kind, low, high)


@dataclasses.dataclass(frozen=True)
class SearchSpec:
    """Everything that determines a search (hashed into ``_search.json``)."""

    vary: tuple[Vary, ...]
    objective: str = "speed"
    target: str | float | None = None
    aggregate: str = "worst"  # over a candidate's starts: "worst" or "mean"
    generations: int = 10
    population: int = 12
    seeds: int = 1  # CPG starts per candidate
    method: str = "cma"  # optimiser: "cma" (pycma CMA-ES) or "openai-es" (antithetic ES + optax Adam)
    learning_rate: float = 0.05  # openai-es: Adam's step size in the unit cube
    holdout: int = 4  # held-out CPG starts the best candidate is re-scored on before best.toml (0: none)
    seed: int = 0
    sigma: float = 0.25  # initial step, in units of each parameter's range
    overrides: tuple[tuple[str, float], ...] = ()
    body_overrides: tuple[tuple[str, float], ...] = ()
    duration: float = 8.0
    window: float = 4.0
    start: str = "random"
    load_signal: str = "foot_normal"
    engine: str = "mjx"  # physics engine (quadgait.engines.simulate.ENGINES)
    swing_rule: str = "flexor_over_extensor"  # quadgait.model.cpg.SWING_RULES
    gait_source: str = "footfall"  # which gait the objective reads (GAIT_SOURCES)
    model: str | None = None
    start_values: tuple[tuple[str, float], ...] = ()  # start point (column, value); default: the base values
    schedule: str | None = None  # the headline objective's speed schedule; None: the bundled one

    def validate(self) -> SearchSpec:
        if not self.vary:
            raise SearchError("a search needs at least one --vary name=lo:hi")
        cols = [v.column for v in self.vary]
        if len(set(cols)) != len(cols):
            raise SearchError("a --vary parameter is given twice")
        parse_objective(self.objective, self.target)
        if self.gait_source not in GAIT_SOURCES:
            raise SearchError(f"--gait-source must be one of {', '.join(GAIT_SOURCES)}, got {self.gait_source!r}")
        if self.objective == "headline":
            _check_headline(self)
        elif self.schedule is not None:
            raise SearchError("--schedule is read by the headline objective only")
        if self.method not in METHODS:
            raise SearchError(f"--method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.method == "openai-es" and (self.population < 3 or self.population % 2 == 0):
            raise SearchError(f"--method openai-es needs an odd --population of at least 3 (the mean and pairs), "
                              f"got {self.population}")
        if not self.learning_rate > 0:
            raise SearchError("--learning-rate must be positive")
        if self.aggregate not in ("worst", "mean"):
            raise SearchError(f"--aggregate must be worst or mean, got {self.aggregate!r}")
        for name, lo in (("generations", 1), ("population", 2), ("seeds", 1), ("holdout", 0)):
            if getattr(self, name) < lo:
                raise SearchError(f"--{name} must be at least {lo}")
        if not (0 < self.sigma <= 1):
            raise SearchError("--sigma must be in (0, 1] (a fraction of each range)")
        if not (0 <= self.seed < 2**32):
            raise SearchError(f"--seed must be in [0, 2**32), got {self.seed}")
        return self

    def sweep_spec(self) -> SweepSpec:
        """The evaluation of one generation as a sweep chunk (same storage and simulator path)."""
        axes = tuple(Axis(v.column, v.kind, None, v.low, v.high) for v in self.vary)
        return SweepSpec(
            axes=axes,
            overrides=self.overrides,
            body_overrides=self.body_overrides,
            sampling="random",
            samples=self.population,
            seed=self.seed,
            replicates=self.seeds,
            duration=self.duration,
            window=self.window,
            start=self.start,
            load_signal=self.load_signal,
            engine=self.engine,
            swing_rule=self.swing_rule,
            chunk=self.population * self.seeds,
            model=self.model,
        )

    def to_json(self) -> dict[str, Any]:
        return spec_json(self)

    def digest(self, body: Body) -> str:
        return spec_digest(self, body)


def _check_headline(spec) -> None:
    """The headline objective's own refusals: footfall gaits only, no speed parameter varied or fixed."""
    from quadgait.inputs.schedule import (
        SPEED_PARAMETERS,
        default_schedule,
        load_schedule,
    )

    if spec.gait_source != "footfall":
        raise SearchError("the headline objective reads the footfall gait; drop --gait-source cpg")
    named = [v.column for v in spec.vary] + [c for c, _ in spec.overrides]
    clash = [c for c in named if c in SPEED_PARAMETERS]
    if clash:
        raise SearchError(f"{clash[0]} is set by the headline's speed schedule; do not also vary or set it")
    load_schedule(spec.schedule) if spec.schedule else default_schedule()


def spec_json(spec) -> dict[str, Any]:
    """A search-like spec (vary, overrides, body_overrides, start_values) as plain JSON."""
    d = dataclasses.asdict(spec)
    d["vary"] = [dataclasses.asdict(v) for v in spec.vary]
    d["overrides"] = dict(spec.overrides)
    d["body_overrides"] = dict(spec.body_overrides)
    d["start_values"] = dict(spec.start_values)
    return d


def spec_digest(spec, body: Body) -> str:
    """sha256 of a search-like spec less ``generations`` (more of them resume), the model and the version."""
    payload = {k: v for k, v in spec_json(spec).items() if k != "generations"}
    payload = {"spec": payload, "model_sha256": body.xml_hash, "quadgait": __version__}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def prepare_output(out: Path, kind: str, digest: str, manifest: Callable[[], dict[str, Any]], owned: tuple[str, ...],
                   overwrite: bool, error: type[QuadgaitError]) -> None:
    """Make ``out`` ready for a search-like run of ``kind`` (``"search"``, ``"atlas"``).

    ``out/_<kind>.json`` holds the run's digest under ``<kind>_sha256``. A different run there is
    refused unless ``overwrite``; then its files (the glob patterns ``owned``) are removed. A
    new directory gets the manifest ``manifest()`` with the kind and digest added.
    """
    path = out / f"_{kind}.json"
    key = f"{kind}_sha256"
    if out.exists() and not out.is_dir():
        raise error(f"output {str(out)!r} is a file, not a directory")
    if path.exists():
        old = json.loads(path.read_text())
        if old.get(key) != digest and not overwrite:
            raise error(f"{str(out)!r} holds a different {kind}; use --overwrite or another --out")
        if old.get(key) != digest or overwrite:
            for pattern in owned:
                for p in out.glob(pattern):
                    p.unlink()
            path.unlink(missing_ok=True)
    ensure_writable_dir(out, error)
    if not path.exists():
        doc = {"kind": f"quadgait-{kind}", key: digest, **manifest(),
               "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        write_atomic(path, lambda p: p.write_text(json.dumps(doc, indent=2)))


# --- the optimiser ---------------------------------------------------------------------


class _Randn:
    """pycma's ``randn`` option from a seeded NumPy Generator (pickled with the optimiser)."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def _start_point(spec: SearchSpec, body: Body) -> np.ndarray:
    """The base values (Table 1 with overrides, the body's own) in unit coordinates, clipped."""
    base = with_overrides(TABLE1, dict(spec.overrides))
    fixed_body = dict(spec.body_overrides)
    given = dict(spec.start_values)
    x = []
    for v in spec.vary:
        if v.column in given:
            value = float(given[v.column])
        elif v.kind == "model":
            value = float(getattr(base, v.column))
        else:
            value = fixed_body.get(v.column, current_value(body, v.column))
        x.append((value - v.low) / (v.high - v.low))
    return np.clip(np.asarray(x), 0.0, 1.0)


class OpenAIES:
    """OpenAI-ES (Salimans et al. 2017) in the unit cube, for searches over many parameters.

    Each generation: the mean itself, then ``k`` antithetic pairs mean +/- sigma * eps
    (population = 2k + 1). The scores of the pairs are replaced by their centred ranks
    (fitness shaping: only the order counts, so a fall's penalty does not swamp the
    estimate), and the antithetic gradient estimate of the score,
    sum_i (r+_i - r-_i) eps_i / (2 k sigma), feeds an optax optimiser (Adam) that moves the
    mean, clipped to the cube. The state is plain arrays and a NumPy Generator (pickled for
    resume); the optax transformation is rebuilt from ``learning_rate``.
    """

    def __init__(self, x0: np.ndarray, sigma: float, popsize: int, seed: int, learning_rate: float = 0.05):
        if popsize < 3 or popsize % 2 == 0:
            raise SearchError(f"--method openai-es needs an odd --population of at least 3 (the mean and pairs), "
                              f"got {popsize}")
        self.mean = np.asarray(x0, dtype=np.float64).copy()
        self.sigma = float(sigma)
        self.pairs = (popsize - 1) // 2
        self.learning_rate = float(learning_rate)
        self.rng = np.random.default_rng(seed)
        self.opt_state = self._transform().init(self.mean)
        self._eps: np.ndarray | None = None

    def _transform(self):
        import optax

        return optax.adam(self.learning_rate)

    def ask(self) -> np.ndarray:
        self._eps = self.rng.standard_normal((self.pairs, self.mean.size))
        step = self.sigma * self._eps
        return np.vstack([self.mean[None], self.mean + step, self.mean - step])

    def tell(self, unit, scores) -> None:
        import optax

        scores = np.asarray(scores, dtype=np.float64)
        k = self.pairs
        ranks = np.empty(2 * k)
        ranks[np.argsort(scores[1:], kind="stable")] = np.arange(2 * k)
        shaped = ranks / (2 * k - 1) - 0.5  # centred ranks in [-0.5, 0.5]
        grad = ((shaped[:k] - shaped[k:])[:, None] * self._eps).sum(axis=0) / (2 * k * self.sigma)
        updates, self.opt_state = self._transform().update(grad, self.opt_state, self.mean)
        self.mean = np.clip(np.asarray(optax.apply_updates(self.mean, updates)), 0.0, 1.0)


METHODS = ("cma", "openai-es")


def _new_optimiser(spec: SearchSpec, x0: np.ndarray):
    if spec.method == "openai-es":
        return OpenAIES(x0, spec.sigma, spec.population, spec.seed, spec.learning_rate)
    import cma

    opts = {
        "bounds": [0.0, 1.0],
        "popsize": spec.population,
        "randn": _Randn(spec.seed),
        "seed": spec.seed + 1,  # unused with a custom randn; fixed so pycma prints no warning
        "verbose": -9,
        "CMA_stds": None,
    }
    es = cma.CMAEvolutionStrategy(list(x0), spec.sigma, opts)
    es.inject([x0], force=True)  # the start is a candidate of generation 0: its score is reported
    return es


# The "generation" whose CPG starts are held out: never a real generation's.
HOLDOUT = 2**31 - 1


def _candidates_table(spec: SearchSpec, unit: np.ndarray, generation: int, starts: np.ndarray | None = None):
    import pandas as pd

    if starts is None:
        # CPG starts: the same `seeds` starts for every candidate of a generation, new ones
        # each generation, all from the search's seed.
        starts = np.random.SeedSequence([spec.seed, generation]).generate_state(spec.seeds)
    starts = np.asarray(starts).astype(np.int64)
    n = len(starts)
    values = {v.column: v.low + unit[:, j] * (v.high - v.low) for j, v in enumerate(spec.vary)}
    frame = pd.DataFrame(values)
    frame = frame.loc[frame.index.repeat(n)].reset_index(drop=True)
    frame["candidate"] = np.repeat(np.arange(len(unit)), n)
    frame["replicate"] = np.tile(np.arange(n), len(unit))
    frame["seed"] = np.tile(starts, len(unit))
    frame.index.name = "set_id"
    return frame


def holdout_starts(spec: SearchSpec) -> np.ndarray:
    """The held-out CPG starts the best candidate is re-scored on (none used by any generation)."""
    return np.random.SeedSequence([spec.seed, HOLDOUT]).generate_state(spec.holdout).astype(np.int64)


def evaluate(spec: SearchSpec, unit: np.ndarray, generation: int, body: Body, starts: np.ndarray | None = None):
    """Scores [candidates] (aggregated over starts) and the per-run table of one generation,
    or of ``unit``'s candidates from the given ``starts``. Runs in batches of the search's
    shape (population x seeds), so no new shape is compiled."""
    import pandas as pd

    if spec.objective in CANDIDATE_OBJECTIVES:
        return _evaluate_headline(spec, unit, generation, starts)
    sets = _candidates_table(spec, unit, generation, starts)
    sweep_spec = spec.sweep_spec()
    parts = [run_chunk(sweep_spec, sets.iloc[i:i + sweep_spec.chunk], body)
             for i in range(0, len(sets), sweep_spec.chunk)]
    table = pd.concat(parts, ignore_index=True)
    table["score"] = score(table, spec.objective, spec.target, spec.gait_source)
    table["candidate"] = sets["candidate"].to_numpy()
    grouped = table.groupby("candidate")["score"]
    scores = (grouped.max() if spec.aggregate == "worst" else grouped.mean()).to_numpy()
    return scores, table


def _evaluate_headline(spec: SearchSpec, unit: np.ndarray, generation: int, starts: np.ndarray | None = None):
    """The headline objective (:mod:`quadgait.workflows.headline`): each candidate's own runs along the
    schedule (with k2 = K and 0, from the generation's ``seeds`` starts), scored as a whole."""
    from quadgait.inputs.schedule import default_schedule, load_schedule
    from quadgait.workflows import headline as hl

    schedule = load_schedule(spec.schedule) if spec.schedule else default_schedule()
    if starts is None:
        starts = np.random.SeedSequence([spec.seed, generation]).generate_state(spec.seeds)
    starts = np.asarray(starts).astype(np.int64)
    headline = hl.Headline(starts=len(starts))
    n = len(unit)
    values = [_values(spec, u) for u in unit]
    models = [{**dict(spec.overrides), **{k: v for k, v in vals.items() if k in PARAMETER_INFO}} for vals in values]
    bodies = [{**dict(schedule.body), **dict(spec.body_overrides), **{k: v for k, v in vals.items()
                                                                     if k in BODY_PARAMETERS}} for vals in values]
    sets = hl.design([schedule] * n, models, bodies, headline, starts)
    runs = hl.evaluate(sets, duration=spec.duration, window=spec.window, engine=spec.engine,
                       chunk=min(len(sets), 256), model=spec.model, start=spec.start, load_signal=spec.load_signal,
                       swing_rule=spec.swing_rule)
    table = hl.constraints(runs, headline)
    scores = table["score"].to_numpy()
    runs["score"] = scores[runs["candidate"].to_numpy()]
    return scores, runs


def _atomic_pickle(path: Path, obj: Any) -> None:
    write_atomic(path, lambda p: p.write_bytes(pickle.dumps(obj)))


@dataclasses.dataclass(frozen=True)
class SearchReport:
    out: Path
    generations_run: int
    generations_done: int
    best_score: float
    best: dict[str, float]
    start_score: float
    wall_s: float
    holdout_score: float = math.nan  # the best candidate re-scored on held-out starts (NaN: holdout 0)


def read_history(out: str | Path):
    import pandas as pd

    path = Path(out) / "history.parquet"
    if not path.exists():
        raise SearchError(f"{str(out)!r} holds no search history")
    return pd.read_parquet(path)


def run_search(
    spec: SearchSpec,
    out: str | Path,
    *,
    overwrite: bool = False,
    on_generation: Callable[[dict[str, Any]], None] | None = None,
) -> SearchReport:
    """Run (or resume) a search into ``out``; returns the best candidate found.

    After each generation the optimiser, the history and ``best.toml`` are written
    atomically, so a kill loses at most the generation in flight and rerunning the
    same command continues from the last finished one (with the same random stream).
    """
    import pandas as pd

    from quadgait.inputs.paramfile import write_params
    from quadgait.workflows.sweep import check_design

    spec = spec.validate()
    sweep_spec = spec.sweep_spec()
    body = sweep_spec.body()
    x0 = _start_point(spec, body)
    # Check every bound as a parameter value before anything is written.
    probe = _candidates_table(spec, np.stack([np.zeros(len(spec.vary)), np.ones(len(spec.vary)), x0]), 0)
    check_design(dataclasses.replace(sweep_spec, chunk=len(probe)), probe, body)
    from quadgait.analysis.summary import provenance

    out = Path(out)
    state_path = out / "state.pkl"
    prepare_output(out, "search", spec.digest(body),
                   lambda: {"spec": spec.to_json(), "provenance": provenance(body, sweep_spec.config())},
                   ("state.pkl", "history.parquet", "best.toml"), overwrite, SearchError)

    if state_path.exists():
        saved = pickle.loads(state_path.read_bytes())
        es, history, best = saved["es"], saved["history"], saved["best"]
    else:
        es, history, best = _new_optimiser(spec, x0), [], {"score": math.inf, "unit": x0, "start_score": math.nan}
    start = time.perf_counter()
    ran = 0
    while len(history) < spec.generations:
        g = len(history)
        unit = np.clip(np.asarray(es.ask()), 0.0, 1.0)
        scores, _ = evaluate(spec, unit, g, body)
        es.tell(list(unit), list(scores))
        i = int(np.argmin(scores))
        if g == 0:
            best["start_score"] = float(scores[0])  # the injected start
        if scores[i] < best["score"]:
            best = {**best, "score": float(scores[i]), "unit": unit[i].copy()}
        row = {"generation": g, "best": float(scores[i]), "mean": float(np.mean(scores)),
               "best_so_far": best["score"], "sigma": float(es.sigma),
               **{f"best_{k}": v for k, v in _values(spec, unit[i]).items()}}
        history.append(row)
        write_atomic(out / "history.parquet", lambda p: pd.DataFrame(history).to_parquet(p, index=False))
        _atomic_pickle(state_path, {"es": es, "history": history, "best": best})
        ran += 1
        if on_generation:
            on_generation(row)
    # The winner's curse: the best of many candidates scored on a few starts is flattered by
    # them. Re-score it on held-out starts, then write best.toml with both scores.
    if best.get("holdout_unit") is None or not np.array_equal(best["holdout_unit"], best["unit"]):
        held = math.nan
        if spec.holdout:
            held = float(evaluate(spec, best["unit"][None], HOLDOUT, body, starts=holdout_starts(spec))[0][0])
        best = {**best, "holdout_score": held, "holdout_unit": best["unit"].copy()}
        _atomic_pickle(state_path, {"es": es, "history": history, "best": best})
    _write_best(out, spec, _values(spec, best["unit"]), best, len(history) - 1, write_params)
    return SearchReport(
        out=out,
        generations_run=ran,
        generations_done=len(history),
        best_score=best["score"],
        best=_values(spec, best["unit"]),
        start_score=best["start_score"],
        wall_s=time.perf_counter() - start,
        holdout_score=best["holdout_score"],
    )


def _values(spec: SearchSpec, unit: np.ndarray) -> dict[str, float]:
    return {v.column: float(v.low + float(u) * (v.high - v.low)) for v, u in zip(spec.vary, unit)}


def _write_best(out: Path, spec: SearchSpec, values: dict[str, float], best: dict[str, Any], generation: int,
                write_params) -> None:
    model = {**dict(spec.overrides), **{k: v for k, v in values.items() if k in PARAMETER_INFO}}
    body = {**dict(spec.body_overrides), **{k: v for k, v in values.items() if k in BODY_PARAMETERS}}
    meta = {
        "objective": spec.objective,
        "target": str(spec.target) if spec.target is not None else "",
        "gait_source": spec.gait_source,
        "score": best["score"],  # over the search's own starts
        "holdout_score": best["holdout_score"],  # over held-out starts (NaN: none)
        "holdout_starts": [int(x) for x in holdout_starts(spec)],
        "start_score": best["start_score"],
        "generation": generation,
        "quadgait": __version__,
    }
    if spec.objective in CANDIDATE_OBJECTIVES:
        meta["schedule"] = spec.schedule or "speed_schedule.toml"
    write_params(out / "best.toml", model, body, meta)
