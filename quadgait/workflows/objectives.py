"""Search objectives: what a search minimises and what makes an atlas cell's elite (lower is better).

Objectives are plain functions ``(table, target) -> scores`` of the gait-analysis table of
:func:`quadgait.analysis.summary.to_frame` (one row per run), registered in :data:`OBJECTIVES`;
a new one is a few lines. They read the gait from the columns ``gait`` and ``phase_spread``;
:func:`score` with ``gait_source="cpg"`` hands them the neural gait there instead
(``cpg_gait``, ``cpg_phase_spread``), so every objective can target either gait
(:data:`GAIT_SOURCES`). Their targets are the gait regions of :data:`quadgait.workflows.targets.TARGETS`.
The objectives of :data:`CANDIDATE_OBJECTIVES` (``headline``) score a candidate as a whole
from runs of their own (:func:`evaluate_headline`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from quadgait.analysis.gait import GAIT_SOURCES, source_columns
from quadgait.body import BODY_PARAMETERS
from quadgait.model.params import PARAMETER_INFO
from quadgait.workflows.loop import SearchError, values_of

__all__ = ["OBJECTIVES", "CANDIDATE_OBJECTIVES", "GAIT_SOURCES", "FELL_PENALTY", "IRREGULAR_PENALTY", "objective",
           "parse_objective", "gait_view", "score", "check_headline", "evaluate_headline"]

FELL_PENALTY = 10.0  # a fall costs more than any standing or walking candidate can score
IRREGULAR_PENALTY = 1.0  # no named gait: worse than any regular gait at the wrong speed by < 1 m/s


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
    "circular distance to its region (quadgait.workflows.targets.TARGETS) + duty outside its range + phase spread + 10 if fell",
    True,
)
def pattern_objective(table, target) -> np.ndarray:
    from quadgait.analysis import gait
    from quadgait.workflows import targets

    phases = np.column_stack([np.zeros(len(table))] + [table[f"phase_{leg}"].to_numpy(float) for leg in gait.LEGS[1:]])
    duty = np.column_stack([table[f"duty_{leg}"].to_numpy(float) for leg in gait.LEGS])
    spread = _nan_to(table["phase_spread"], 1.0)
    return (targets.target_distance(phases, target) + targets.duty_distance(duty, target) + spread
            + FELL_PENALTY * _fell(table))


@objective("regular", "any named, regular gait: 1 if irregular or standing + phase spread + 10 if fell", False)
def regular_objective(table, target) -> np.ndarray:
    return _irregular(table) + _nan_to(table["phase_spread"], 1.0) + FELL_PENALTY * _fell(table)


@objective("max_speed", "fastest stable speed: -speed + 1 if irregular + 10 if fell", False)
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
                from quadgait.analysis.gait import FAMILIES
                from quadgait.workflows.targets import TARGETS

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


def check_headline(spec) -> None:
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


def evaluate_headline(spec, unit: np.ndarray, generation: int, starts: np.ndarray | None = None, map_chunks=None):
    """The headline objective (:mod:`quadgait.workflows.headline`): each candidate's own runs along the
    schedule (with k2 = K and 0, from the generation's ``seeds`` starts), scored as a whole;
    through ``map_chunks`` when given (:func:`quadgait.workflows.sweep.run_blocks`)."""
    from quadgait.inputs.schedule import default_schedule, load_schedule
    from quadgait.workflows import headline as hl

    schedule = load_schedule(spec.schedule) if spec.schedule else default_schedule()
    if starts is None:
        starts = np.random.SeedSequence([spec.seed, generation]).generate_state(spec.seeds)
    starts = np.asarray(starts).astype(np.int64)
    headline = hl.Headline(starts=len(starts))
    n = len(unit)
    values = [values_of(spec, u) for u in unit]
    models = [{**dict(schedule.params), **dict(spec.overrides), **{k: v for k, v in vals.items() if k in PARAMETER_INFO}}
              for vals in values]
    bodies = [{**dict(schedule.body), **dict(spec.body_overrides), **{k: v for k, v in vals.items()
                                                                     if k in BODY_PARAMETERS}} for vals in values]
    sets = hl.design([schedule] * n, models, bodies, headline, starts)
    runs = hl.evaluate(sets, duration=spec.duration, window=spec.window, engine=spec.engine,
                       chunk=min(len(sets), 256), model=spec.model, start=spec.start, load_signal=spec.load_signal,
                       swing_rule=spec.swing_rule, map_chunks=map_chunks)
    table = hl.constraints(runs, headline)
    scores = table["score"].to_numpy()
    runs["score"] = scores[runs["candidate"].to_numpy()]
    return scores, runs


