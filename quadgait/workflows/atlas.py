"""The gait atlas: a quality-diversity search for which gaits exist at which speed.

CMA-MAE (Fontaine & Nikolaidis 2023) with the ``ribs`` library: a few CMA-ES emitters
propose parameter sets in the unit cube of the ``--vary`` bounds (the conventions of
:mod:`quadgait.workflows.search`); each generation's candidates, times ``seeds`` CPG starts, run as
one batch of the simulator; each candidate is placed in a grid of *measures* and kept
when it is the most regular set found in its cell.

Measures of a candidate (from its starts that show its most common gait family):

- ``speed``: mean forward speed along the heading (m/s), ``speed_cells`` cells over
  ``[speed_low, speed_high]``;
- ``fore_lag``: RF - LF touchdown phase, and ``hind_lag``: RH - LH, each in [0, 1) over
  ``lag_cells`` cells (trot and walks 0.5 / 0.5; canters and gallops split a pair).

Quality (maximised): minus the objective (lower is better, :func:`quadgait.workflows.objectives.score`;
``regular`` by default, or any sum such as ``pattern:canter+regular``), the worst over
the candidate's starts, minus the fraction of starts that do not show its gait family.
A symmetric body takes its lead (left or right) from the CPG start, so agreement counts
the family (``canter``, ``gallop_transverse``), not the lead.

Output directory::

    _atlas.json          settings, their hash, the measure grid, package version, model hash
    runs-<g>.parquet     every run of generation g (one row per candidate x start)
    elites.parquet       one row per filled cell (less those where every candidate fell): gait,
                         measures, regularity, agreement, parameters
    state.pkl            the scheduler (archives and emitters) after the last generation (resume)
    coverage.png         gait x speed: the cells each gait fills, with its best regularity
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadgait.analysis.gait import GAIT_SOURCES, LEGS, source_columns
from quadgait.analysis.naming import without_lead
from quadgait.body import Body
from quadgait.colors import text_color
from quadgait.errors import QuadgaitError
from quadgait.workflows.loop import (
    RunSettings,
    candidates_table,
    run_generations,
    start_run,
)
from quadgait.workflows.objectives import (
    CANDIDATE_OBJECTIVES,
    check_headline,
    evaluate_headline,
    parse_objective,
    score,
)
from quadgait.workflows.sweep import ChunkMap, run_blocks, write_atomic

__all__ = ["AtlasSpec", "AtlasError", "AtlasReport", "run_atlas", "read_elites", "without_lead", "coverage_plot"]

MEASURES = ("speed", "fore_lag", "hind_lag")
# The quality floor of the archive: below any candidate's (objectives are at most ~15 with a fall).
THRESHOLD_MIN = -100.0


class AtlasError(QuadgaitError):
    """An atlas's settings or output directory are unusable."""


@dataclasses.dataclass(frozen=True)
class AtlasSpec(RunSettings):
    """Everything that determines an atlas (hashed into ``_atlas.json``, less ``generations``): what it
    varies and how it maps, and the settings of its runs (:class:`~quadgait.workflows.loop.RunSettings`)."""

    objective: str = "regular"
    target: str | float | None = None
    generations: int = 10
    emitters: int = 2
    batch: int = 8  # candidates per emitter and generation
    seeds: int = 2  # CPG starts per candidate
    seed: int = 0
    sigma: float = 0.2  # initial step of each emitter, a fraction of each range
    learning_rate: float = 0.01  # CMA-MAE threshold learning rate (1.0 would be CMA-ME)
    speed_low: float = 0.0
    speed_high: float = 3.0
    speed_cells: int = 15
    lag_cells: int = 10

    @property
    def population(self) -> int:
        return self.emitters * self.batch

    def validate(self) -> AtlasSpec:
        self.check_vary(AtlasError, "an atlas")
        try:
            parse_objective(self.objective, self.target)
        except QuadgaitError as e:
            raise AtlasError(str(e)) from None
        if self.gait_source not in GAIT_SOURCES:
            raise AtlasError(f"--gait-source must be one of {', '.join(GAIT_SOURCES)}, got {self.gait_source!r}")
        if self.objective in CANDIDATE_OBJECTIVES:
            try:
                check_headline(self)
            except QuadgaitError as e:
                raise AtlasError(str(e)) from None
        elif self.schedule is not None:
            raise AtlasError("--schedule is read by the headline objective only")
        for name, lo in (("generations", 1), ("emitters", 1), ("batch", 2), ("seeds", 1), ("speed_cells", 1),
                         ("lag_cells", 1)):
            if getattr(self, name) < lo:
                raise AtlasError(f"--{name.replace('_', '-')} must be at least {lo}")
        if not (0 < self.sigma <= 1):
            raise AtlasError("--sigma must be in (0, 1] (a fraction of each range)")
        if not (0 < self.learning_rate <= 1):
            raise AtlasError("--learning-rate must be in (0, 1]")
        if not (math.isfinite(self.speed_low) and math.isfinite(self.speed_high) and self.speed_low < self.speed_high):
            raise AtlasError(f"--speed range must be LO < HI, got {self.speed_low}:{self.speed_high}")
        if not (0 <= self.seed < 2**32):
            raise AtlasError(f"--seed must be in [0, 2**32), got {self.seed}")
        return self

    def grid(self) -> dict[str, Any]:
        """The measure grid: ranges, cell counts and cell sizes (the resolution)."""
        return {
            "measures": list(MEASURES),
            "ranges": [[self.speed_low, self.speed_high], [0.0, 1.0], [0.0, 1.0]],
            "cells": [self.speed_cells, self.lag_cells, self.lag_cells],
            "resolution": [(self.speed_high - self.speed_low) / self.speed_cells, 1.0 / self.lag_cells,
                           1.0 / self.lag_cells],
        }


# --- evaluation --------------------------------------------------------------------------


def _summaries(spec: AtlasSpec, runs) -> dict[str, np.ndarray]:
    """Per candidate: quality, measures, modal gait and family, agreement, regularity, speed."""
    cols = source_columns(spec.gait_source)
    n = int(runs["candidate"].max()) + 1
    out = {k: np.full(n, np.nan) for k in ("objective", "speed", "fore_lag", "hind_lag", "phase_spread",
                                           "agreement", "score_worst")}
    out["gait"] = np.full(n, "", dtype=object)
    out["family"] = np.full(n, "", dtype=object)
    out["starts_agreeing"] = np.zeros(n, np.int64)
    out["first_run"] = np.zeros(n, np.int64)
    fell = (runs["fell"].to_numpy(bool) | runs["diverged"].to_numpy(bool))
    gaits = np.where(fell, "fell", runs[cols["gait"]].astype(str).to_numpy())
    families = np.asarray([without_lead(g) for g in gaits], dtype=object)
    for c, rows in runs.groupby("candidate").indices.items():
        fam, counts = np.unique(families[rows], return_counts=True)
        order = sorted(range(len(fam)), key=lambda i: (-counts[i], fam[i] in ("irregular", "standing", "fell")))
        modal = fam[order[0]]
        members = rows[families[rows] == modal]
        best = members[np.argmin(runs["score"].to_numpy()[members])]
        out["gait"][c], out["family"][c] = gaits[best], modal
        out["starts_agreeing"][c] = len(members)
        out["agreement"][c] = len(members) / len(rows)
        out["first_run"][c] = rows[0]
        phases = {leg: float(runs[cols[f"phase_{leg}"]].to_numpy()[best]) for leg in LEGS[1:]}
        out["fore_lag"][c] = phases["RF"] % 1.0 if math.isfinite(phases["RF"]) else np.nan
        lag = phases["RH"] - phases["LH"]
        out["hind_lag"][c] = lag % 1.0 if math.isfinite(lag) else np.nan
        out["speed"][c] = float(np.nanmean(runs["speed_mps"].to_numpy(float)[members])) if not fell[members].all() \
            else np.nan
        out["phase_spread"][c] = float(runs[cols["phase_spread"]].to_numpy(float)[best])
        worst = float(np.max(runs["score"].to_numpy()[rows]))
        out["score_worst"][c] = worst
        out["objective"][c] = -worst - (1.0 - out["agreement"][c])
    return out


def evaluate(spec: AtlasSpec, unit: np.ndarray, generation: int, body: Body, map_chunks: ChunkMap | None = None):
    """Per-candidate summaries and the per-run table of one generation.

    With the headline objective a candidate is placed by its runs at the schedule's fastest
    command with k2 = K (which fast gait, how fast), and its quality is minus its headline score.
    """
    if spec.objective in CANDIDATE_OBJECTIVES:
        scores, runs = evaluate_headline(spec, unit, generation, map_chunks=map_chunks)
        top = runs["speed_command"].to_numpy() == runs.groupby("candidate")["speed_command"].transform("max").to_numpy()
        summary = _summaries(spec, runs[(runs["arm"] == "K").to_numpy() & top].reset_index(drop=True))
        summary["score_worst"], summary["objective"] = scores, -scores
        runs.insert(0, "generation", generation)
        return summary, runs
    sets = candidates_table(spec, unit, generation)  # the same starts for every candidate
    runs = run_blocks(spec.sweep_spec(), [(0, sets)], body, map_chunks)[0]
    runs["score"] = score(runs, spec.objective, spec.target, spec.gait_source)
    runs["candidate"] = sets["candidate"].to_numpy()
    runs.insert(0, "generation", generation)
    return _summaries(spec, runs), runs


def _measures(spec: AtlasSpec, summary: dict[str, np.ndarray]) -> np.ndarray:
    """Measures [n, 3] for the archive; a candidate with no phases goes to lag 0 (its quality is low)."""
    m = np.column_stack([summary[k] for k in MEASURES]).astype(float)
    m[:, 0] = np.where(np.isfinite(m[:, 0]), m[:, 0], spec.speed_low)
    m[:, 1:] = np.where(np.isfinite(m[:, 1:]), m[:, 1:], 0.0)
    return m


# --- the scheduler -------------------------------------------------------------------------


def _new_scheduler(spec: AtlasSpec, x0: np.ndarray):
    from ribs.archives import GridArchive
    from ribs.emitters import EvolutionStrategyEmitter
    from ribs.schedulers import Scheduler

    grid = spec.grid()
    dim = len(spec.vary)
    fields = {"eval_id": ((), np.int64)}
    archive = GridArchive(solution_dim=dim, dims=grid["cells"], ranges=grid["ranges"],
                          learning_rate=spec.learning_rate, threshold_min=THRESHOLD_MIN, seed=spec.seed,
                          extra_fields=fields)
    result = GridArchive(solution_dim=dim, dims=grid["cells"], ranges=grid["ranges"], seed=spec.seed,
                         extra_fields=fields)
    seeds = np.random.SeedSequence(spec.seed).spawn(spec.emitters)
    emitters = [EvolutionStrategyEmitter(archive, x0=x0, sigma0=spec.sigma, ranker="imp", selection_rule="mu",
                                         restart_rule="basic", bounds=[(0.0, 1.0)] * dim, batch_size=spec.batch,
                                         seed=s) for s in seeds]
    return Scheduler(archive, emitters, result_archive=result)


@dataclasses.dataclass(frozen=True)
class AtlasReport:
    out: Path
    generations_run: int
    generations_done: int
    cells_filled: int
    cells_total: int
    runs_evaluated: int
    wall_s: float
    gaits: dict[str, int]  # cells per gait name


def read_elites(out: str | Path):
    """The elite table of an atlas directory (one row per filled cell)."""
    import pandas as pd

    path = Path(out) / "elites.parquet"
    if not path.exists():
        raise AtlasError(f"{str(out)!r} holds no atlas elites")
    return pd.read_parquet(path)


def _elite_table(spec: AtlasSpec, scheduler, evaluations: list[dict[str, Any]]):
    """One row per filled cell of the result archive, with its evaluation's fields."""
    import pandas as pd

    data = scheduler.result_archive.data()
    if len(data["index"]) == 0:
        return pd.DataFrame()
    rows = []
    grid = scheduler.result_archive.int_to_grid_index(data["index"])
    for k in range(len(data["index"])):
        ev = evaluations[int(data["eval_id"][k])]
        if ev["family"] == "fell":  # a cell where every candidate fell holds no gait
            continue
        unit = data["solution"][k]
        row = {"cell": int(data["index"][k]), "speed_cell": int(grid[k, 0]), "fore_lag_cell": int(grid[k, 1]),
               "hind_lag_cell": int(grid[k, 2]), "gait": ev["gait"], "family": ev["family"],
               "speed_mps": ev["speed"], "fore_lag": ev["fore_lag"], "hind_lag": ev["hind_lag"],
               "phase_spread": ev["phase_spread"], "starts_agreeing": ev["starts_agreeing"],
               "starts": spec.seeds, "quality": float(data["objective"][k]), "worst_score": ev["score_worst"],
               "generation": ev["generation"], "seeds": ev["seeds"]}
        for j, v in enumerate(spec.vary):
            row[v.column] = float(v.low + unit[j] * (v.high - v.low))
        rows.append(row)
    if not rows:
        return pd.DataFrame()
    return pd.DataFrame(rows).sort_values(["gait", "speed_mps"], kind="stable").reset_index(drop=True)


def run_atlas(spec: AtlasSpec, out: str | Path, *, overwrite: bool = False,
              on_generation: Callable[[dict[str, Any]], None] | None = None,
              map_chunks: ChunkMap | None = None) -> AtlasReport:
    """Run (or resume) an atlas into ``out``; each generation through ``map_chunks`` when given (a Ray
    cluster: :func:`quadgait.workflows.distributed.ray_map_chunks`), with the same numbers.

    After each generation its runs, the elite table and the scheduler are written
    atomically: a kill loses at most the generation in flight, and rerunning the same
    command continues from the last finished one with the same random streams.
    """
    import pandas as pd

    spec, body, x0, out = start_run(spec, out, "atlas", ("runs-*.parquet", "state.pkl", "elites.parquet", "coverage.png"),
                                    overwrite, AtlasError, manifest=lambda: {"grid": spec.grid()})

    def step(state: dict[str, Any], generation: int) -> tuple[dict[str, Any], dict[str, Any]]:
        scheduler, evaluations = state["scheduler"], state["evaluations"]
        unit = np.clip(scheduler.ask(), 0.0, 1.0)
        summary, runs = evaluate(spec, unit, generation, body, map_chunks=map_chunks)
        ids = np.arange(len(evaluations), len(evaluations) + len(unit))
        seeds = runs.groupby("candidate")["seed"].apply(lambda x: list(dict.fromkeys(x)))  # its starts, in order
        for c in range(len(unit)):
            evaluations.append({**{k: (v[c].item() if hasattr(v[c], "item") else v[c]) for k, v in summary.items()},
                                "generation": generation, "seeds": [int(s) for s in seeds[c]]})
        scheduler.tell(summary["objective"], _measures(spec, summary), eval_id=ids)
        runs["eval_id"] = ids[runs["candidate"].to_numpy()]
        write_atomic(out / f"runs-{generation:05d}.parquet", lambda p: runs.to_parquet(p, index=False))
        elites = _elite_table(spec, scheduler, evaluations)
        write_atomic(out / "elites.parquet", lambda p: elites.to_parquet(p, index=False))
        row = {"generation": generation, "cells": len(elites),
               "gaits": int(elites["gait"].nunique()) if len(elites) else 0}
        return {**state, "scheduler": scheduler, "evaluations": evaluations, "runs": state["runs"] + len(runs)}, row

    fresh = lambda: {"scheduler": _new_scheduler(spec, x0), "evaluations": [], "runs": 0}  # noqa: E731
    state, ran, wall = run_generations(out / "state.pkl", spec.generations, fresh, step, on_generation)
    generation = state["generation"]
    elites = read_elites(out) if (out / "elites.parquet").exists() else pd.DataFrame()
    if len(elites):
        coverage_plot(elites, spec, out / "coverage.png")
    grid = spec.grid()
    return AtlasReport(out=out, generations_run=ran, generations_done=generation, cells_filled=len(elites),
                       cells_total=int(np.prod(grid["cells"])), runs_evaluated=state["runs"],
                       wall_s=wall,
                       gaits=elites["gait"].value_counts().to_dict() if len(elites) else {})


# --- the picture ---------------------------------------------------------------------------


def coverage_plot(elites, spec: AtlasSpec, path: str | Path | None = None):
    """Gait x speed: for each gait found, the archive cells it fills per speed cell (numbers)
    and the best regularity there (colour: quality, higher is better). Each number is black or
    white, whichever contrasts more with its cell (:func:`quadgait.colors.text_color`)."""
    from matplotlib.figure import Figure

    from quadgait.analysis.gait import GAIT_NAMES

    gaits = [g for g in GAIT_NAMES if g in set(elites["gait"])]
    edges = np.linspace(spec.speed_low, spec.speed_high, spec.speed_cells + 1)
    counts = np.zeros((len(gaits), spec.speed_cells), int)
    best = np.full((len(gaits), spec.speed_cells), np.nan)
    for i, g in enumerate(gaits):
        sub = elites[elites["gait"] == g]
        for _, r in sub.iterrows():
            k = int(r["speed_cell"])
            counts[i, k] += 1
            best[i, k] = np.nanmax([best[i, k], r["quality"]])
    fig = Figure(figsize=(max(6.0, 0.5 * spec.speed_cells + 2.5), 0.45 * max(len(gaits), 1) + 1.8),
                 layout="constrained")
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(edges, np.arange(len(gaits) + 1), np.ma.masked_invalid(best), cmap="viridis",
                         shading="flat", edgecolors="white", linewidth=0.5)
    faces = mesh.to_rgba(np.ma.masked_invalid(best))  # the cells' colours, as drawn
    for i in range(len(gaits)):
        for k in range(spec.speed_cells):
            if counts[i, k]:
                ax.text((edges[k] + edges[k + 1]) / 2, i + 0.5, str(counts[i, k]), ha="center", va="center",
                        fontsize=7, color=text_color(faces[i, k]))
    ax.set_yticks(np.arange(len(gaits)) + 0.5, gaits)
    ax.set_xlabel("measured speed (m/s)")
    ax.set_xlim(edges[0], edges[-1])
    fig.colorbar(mesh, ax=ax, label="best quality (-score)")
    res = spec.grid()["resolution"]
    ax.set_title(f"gait atlas ({spec.gait_source} gait): cells filled per speed cell of {res[0]:.2g} m/s "
                 f"(lag cells {res[1]:.2g} stride)", fontsize=9)
    if path is not None:
        fig.savefig(path)
    return fig
