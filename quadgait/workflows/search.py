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

The objectives are :mod:`quadgait.workflows.objectives`; the resumable generation loop, shared
with the atlas, is :mod:`quadgait.workflows.loop`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadgait._version import __version__
from quadgait.body import BODY_PARAMETERS, Body
from quadgait.model.params import PARAMETER_INFO
from quadgait.workflows.loop import (
    RunSettings,
    SearchError,
    Vary,
    atomic_pickle,
    candidates_table,
    parse_vary,
    run_generations,
    start_run,
    values_of,
)
from quadgait.workflows.objectives import (
    CANDIDATE_OBJECTIVES,
    GAIT_SOURCES,
    OBJECTIVES,
    check_headline,
    evaluate_headline,
    objective,
    parse_objective,
    score,
)
from quadgait.workflows.sweep import ChunkMap, run_blocks, write_atomic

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

# --- spec ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SearchSpec(RunSettings):
    """Everything that determines a search (hashed into ``_search.json``): what it varies and how it
    searches, and the settings of its runs (:class:`~quadgait.workflows.loop.RunSettings`)."""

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

    def validate(self) -> SearchSpec:
        self.check_vary(SearchError, "a search")
        parse_objective(self.objective, self.target)
        if self.gait_source not in GAIT_SOURCES:
            raise SearchError(f"--gait-source must be one of {', '.join(GAIT_SOURCES)}, got {self.gait_source!r}")
        if self.objective == "headline":
            check_headline(self)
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


# --- the optimiser ---------------------------------------------------------------------


class _Randn:
    """pycma's ``randn`` option from a seeded NumPy Generator (pickled with the optimiser)."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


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


def holdout_starts(spec: SearchSpec) -> np.ndarray:
    """The held-out CPG starts the best candidate is re-scored on (none used by any generation)."""
    return np.random.SeedSequence([spec.seed, HOLDOUT]).generate_state(spec.holdout).astype(np.int64)


def evaluate(spec: SearchSpec, unit: np.ndarray, generation: int, body: Body, starts: np.ndarray | None = None,
             map_chunks: ChunkMap | None = None):
    """Scores [candidates] (aggregated over starts) and the per-run table of one generation,
    or of ``unit``'s candidates from the given ``starts``. Runs in batches of the search's
    shape (population x seeds), so no new shape is compiled; through ``map_chunks`` when given
    (a Ray cluster: :func:`quadgait.workflows.sweep.run_blocks`)."""
    import pandas as pd

    if spec.objective in CANDIDATE_OBJECTIVES:
        return evaluate_headline(spec, unit, generation, starts, map_chunks=map_chunks)
    sets = candidates_table(spec, unit, generation, starts)
    sweep_spec = spec.sweep_spec()
    blocks = [(k, sets.iloc[i:i + sweep_spec.chunk]) for k, i in enumerate(range(0, len(sets), sweep_spec.chunk))]
    parts = run_blocks(sweep_spec, blocks, body, map_chunks)
    table = pd.concat(parts, ignore_index=True)
    table["score"] = score(table, spec.objective, spec.target, spec.gait_source)
    table["candidate"] = sets["candidate"].to_numpy()
    grouped = table.groupby("candidate")["score"]
    scores = (grouped.max() if spec.aggregate == "worst" else grouped.mean()).to_numpy()
    return scores, table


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


def run_search(spec: SearchSpec, out: str | Path, *, overwrite: bool = False,
               on_generation: Callable[[dict[str, Any]], None] | None = None,
               map_chunks: ChunkMap | None = None) -> SearchReport:
    """Run (or resume) a search into ``out``; returns the best candidate found.

    ``map_chunks``: where each generation's candidates run (None: here; a Ray cluster:
    :func:`quadgait.workflows.distributed.ray_map_chunks`); the numbers are the same.

    After each generation the optimiser, the history and ``best.toml`` are written
    atomically, so a kill loses at most the generation in flight and rerunning the
    same command continues from the last finished one (with the same random stream;
    :func:`quadgait.workflows.loop.run_generations`).
    """
    import pandas as pd

    from quadgait.inputs.paramfile import write_params

    spec, body, x0, out = start_run(spec, out, "search", ("state.pkl", "history.parquet", "best.toml"), overwrite,
                                    SearchError)
    state_path = out / "state.pkl"

    def step(state: dict[str, Any], g: int) -> tuple[dict[str, Any], dict[str, Any]]:
        es, history, best = state["es"], state["history"], state["best"]
        unit = np.clip(np.asarray(es.ask()), 0.0, 1.0)
        scores, _ = evaluate(spec, unit, g, body, map_chunks=map_chunks)
        es.tell(list(unit), list(scores))
        i = int(np.argmin(scores))
        if g == 0:
            best["start_score"] = float(scores[0])  # the injected start
        if scores[i] < best["score"]:
            best = {**best, "score": float(scores[i]), "unit": unit[i].copy()}
        row = {"generation": g, "best": float(scores[i]), "mean": float(np.mean(scores)),
               "best_so_far": best["score"], "sigma": float(es.sigma),
               **{f"best_{k}": v for k, v in values_of(spec, unit[i]).items()}}
        history = [*history, row]
        write_atomic(out / "history.parquet", lambda p: pd.DataFrame(history).to_parquet(p, index=False))
        return {**state, "es": es, "history": history, "best": best}, row

    fresh = lambda: {"es": _new_optimiser(spec, x0), "history": [],  # noqa: E731
                     "best": {"score": math.inf, "unit": x0, "start_score": math.nan}}
    state, ran, wall = run_generations(state_path, spec.generations, fresh, step, on_generation)
    best, history = state["best"], state["history"]
    # The winner's curse: the best of many candidates scored on a few starts is flattered by
    # them. Re-score it on held-out starts, then write best.toml with both scores.
    if best.get("holdout_unit") is None or not np.array_equal(best["holdout_unit"], best["unit"]):
        held = math.nan
        if spec.holdout:
            held = float(evaluate(spec, best["unit"][None], HOLDOUT, body, starts=holdout_starts(spec),
                                  map_chunks=map_chunks)[0][0])
        best = {**best, "holdout_score": held, "holdout_unit": best["unit"].copy()}
        atomic_pickle(state_path, {**state, "best": best})
    _write_best(out, spec, values_of(spec, best["unit"]), best, len(history), write_params)
    return SearchReport(
        out=out,
        generations_run=ran,
        generations_done=len(history),
        best_score=best["score"],
        best=values_of(spec, best["unit"]),
        start_score=best["start_score"],
        wall_s=wall,
        holdout_score=best["holdout_score"],
    )


def _write_best(out: Path, spec: SearchSpec, values: dict[str, float], best: dict[str, Any], generations: int,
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
        "generations": generations,  # how many generations the search had run when it wrote this file
        # The search's run settings: `quadgait run --params best.toml` applies them ([meta], quadgait.inputs.paramfile).
        "engine": spec.engine, "duration": spec.duration, "window": spec.window, "start": spec.start,
        "load_signal": spec.load_signal, "swing_rule": spec.swing_rule,
        "quadgait": __version__,
    }
    if spec.objective in CANDIDATE_OBJECTIVES:
        meta["schedule"] = spec.schedule or "speed_schedule.toml"
    write_params(out / "best.toml", model, body, meta)
