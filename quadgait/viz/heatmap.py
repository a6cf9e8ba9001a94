"""Gait-phase diagrams of a sweep: which gait (and how fast) over one or two parameters.

A sweep result is a pandas DataFrame with one row per simulated set (see
:func:`quadgait.analysis.summary.to_frame`): a column per model parameter under its readable
name, optional body-parameter and ``speed_command`` columns, and the gait fields
(``gait``, ``speed_mps``, ``fell``, ...).

- :func:`heatmap`: cells on the (x, y) grid of distinct values, coloured by the most
  common gait of the rows in each cell (:data:`quadgait.viz.plot.GAIT_COLORS`), with the
  mean speed as numbers in the cells (small grids) or labelled contour lines (large
  grids). A third varied column is drawn as small multiples (``facet``), fixed at its
  nearest value (``select``) or aggregated over (the title says so).
- :func:`profile`: gait and speed along one axis.
- :func:`varied_columns`: which columns of a frame take more than one value.

Rules shared by both plots:

- Columns are named by readable name or paper symbol (``"k2"``, ``"s"``, ``"T_r"``,
  resolved with :func:`quadgait.model.params.resolve_name`); body parameters, ``speed_command``
  and any other column of the frame are used as they are.
- ``gait_source="footfall"`` (default) plots the footfall gait (column ``gait``),
  ``"cpg"`` the CPG's neural gait (``cpg_gait``); the title says which.
- A row flagged ``fell`` or ``diverged`` counts as gait ``fell``.
- The gait of a cell is the mode over its rows (replicate seeds and every column not
  plotted); ties go to the gait first in :data:`quadgait.analysis.gait.GAIT_NAMES` (named gaits
  before ``standing``, ``irregular`` and ``fell``).
- The speed of a cell is the mean ``speed_mps`` of its rows that did not fall (m/s);
  NaN when all fell.
- Parameter values are compared as float32 shortest decimals (as the simulator holds
  them), so 0.04 and float32(0.04) are one grid value.
- A numeric axis is drawn at its true values with cell edges at the midpoints between
  neighbours (non-uniform grids are fine); a positive axis spaced geometrically over a
  decade or more is drawn on a log scale. Text columns are categorical.

Only ``matplotlib.figure.Figure`` objects are used (no pyplot state), so this works
headless and in parallel.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.colors import BoundaryNorm, ListedColormap, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator, NullLocator

from quadgait.analysis.gait import GAIT_NAMES, GAIT_SOURCES, source_columns
from quadgait.body import BODY_PARAMETERS
from quadgait.errors import ParameterError, QuadgaitError
from quadgait.model.params import PARAMETER_INFO, resolve_name
from quadgait.viz.plot import GAIT_COLORS

__all__ = ["heatmap", "profile", "varied_columns", "resolve_column", "axis_label"]

SPEED_COMMAND = "speed_command"
ANNOTATE = ("speed", "none")
_OTHER = "_other_gait"
_FLAGGED = "_contact_flag"
MARK_COLOR = "#d62728"
SUFFIXES = (".png", ".svg", ".pdf")
# Per-cell speed numbers up to this many distinct values on each axis, contours beyond.
MAX_ANNOTATED = 12
# Explicit ticks at every value up to this many distinct values.
MAX_TICKS = 12
MAX_FACETS = 48
_OTHER_UNITS = {"speed_mps": "m/s", "stride_period": "s", SPEED_COMMAND: "m/s"}
_GAIT = "_gait"


# --- names and labels ------------------------------------------------------------


def _sweep_axes(df: pd.DataFrame) -> list[str]:
    """The columns of df that can be sweep axes (model, body parameters, speed_command)."""
    return [c for c in df.columns
            if c in PARAMETER_INFO or c in BODY_PARAMETERS or c == SPEED_COMMAND]


def resolve_column(df: pd.DataFrame, name: str) -> str:
    """The column of ``df`` that ``name`` means: a column as named, else a parameter symbol.

    ``resolve_column(df, "k2") == "load_feedback_gain"``. Raises :class:`QuadgaitError`
    naming ``name`` when it is neither a column nor a parameter, or when the parameter
    is not a column of ``df``.
    """
    if not isinstance(name, str) or not name.strip():
        raise QuadgaitError(f"a column name must be a non-empty string, got {name!r}")
    if name in df.columns:
        return name
    folded = [c for c in df.columns if isinstance(c, str) and c.lower() == name.strip().lower()]
    if len(folded) == 1:
        return folded[0]
    if name.strip() == "speed" and "speed_command" in df.columns:
        return "speed_command"  # the sweep axis `speed` is stored as speed_command
    try:
        field = resolve_name(name)
    except ParameterError:
        field = None
    present = ", ".join(_sweep_axes(df)) or "none"
    if field is not None:
        if field in df.columns:
            return field
        raise QuadgaitError(
            f"column {name!r} (parameter {field}) is not in the sweep result; "
            f"parameter columns present: {present}")
    raise QuadgaitError(
        f"unknown column {name!r}: not a column of the sweep result, a model parameter "
        f"or a body parameter; parameter columns present: {present}")


def _unit(col: str) -> str | None:
    if col in PARAMETER_INFO:
        unit = PARAMETER_INFO[col].unit
        return None if unit == "1" else unit
    if col in BODY_PARAMETERS:
        m = re.search(r"\(([^)]*)\)", BODY_PARAMETERS[col])
        return m.group(1) if m else None
    return _OTHER_UNITS.get(col)


def axis_label(col: str) -> str:
    """``"k2 — load_feedback_gain (1/N)"`` for a parameter, ``"trunk_mass (kg)"`` for a body one."""
    unit = _unit(col)
    text = f"{PARAMETER_INFO[col].symbol} — {col}" if col in PARAMETER_INFO else col
    return f"{text} ({unit})" if unit else text


def _short(col: str) -> str:
    return PARAMETER_INFO[col].symbol if col in PARAMETER_INFO else col


def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return "nan" if not math.isfinite(v) else format(float(v), ".4g")
    return str(v)


# --- values ------------------------------------------------------------------------


def _is_numeric(s: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)


def _canon(s: pd.Series) -> pd.Series:
    """Numeric columns as float32 shortest decimals (grid keys); others as strings."""
    if _is_numeric(s):
        if pd.api.types.is_integer_dtype(s):
            return s
        v = s.to_numpy(np.float64, na_value=np.nan)
        ok = np.isfinite(v)
        out = np.full(v.shape, np.nan)
        if ok.any():
            uniq, inv = np.unique(v[ok].astype(np.float32), return_inverse=True)
            out[ok] = np.asarray([float(str(u)) for u in uniq])[inv]
        return pd.Series(out, index=s.index, name=s.name)
    return s.map(lambda v: v if v is None or (isinstance(v, float) and math.isnan(v)) else str(v))


def varied_columns(df: pd.DataFrame, candidates: Iterable[str]) -> list[str]:
    """The columns among ``candidates`` that take more than one value in ``df``.

    Names in either spelling (``"k2"``); candidates that are not columns of ``df`` are
    ignored. Values are compared as the grid compares them (float32 shortest decimals);
    NaN counts as a value. Returned as column names, in the order given, without repeats.
    """
    out: list[str] = []
    for name in candidates:
        try:
            col = resolve_column(df, name)
        except QuadgaitError:
            continue
        if col not in out and _canon(df[col]).nunique(dropna=False) > 1:
            out.append(col)
    return out


def _gaits(df: pd.DataFrame, column: str = "gait") -> pd.Series:
    """The gait of each row (from ``column``); ``fell`` where the row is flagged fell or diverged."""
    if column not in df.columns:
        more = " (a result of quadgait < 0.3 has no neural gait: rerun the sweep)" if column == "cpg_gait" else ""
        raise QuadgaitError(f"the sweep result has no {column!r} column{more}")
    g = df[column].astype(object)
    g = g.where(g.notna() & (g != ""), None)  # "": not analysed (e.g. no CPG phases given)
    flagged = np.zeros(len(df), bool)
    for flag in ("fell", "diverged"):
        if flag in df.columns:
            flagged |= df[flag].fillna(False).astype(bool).to_numpy()
    g = g.where(~flagged, "fell")
    unknown = sorted(set(g.dropna()) - set(GAIT_NAMES))
    if unknown:
        raise QuadgaitError(f"unknown gait name(s) in the {column!r} column: {', '.join(map(str, unknown))}")
    return g


def _source_column(gait_source: str) -> str:
    """The column holding the gait of ``gait_source`` (quadgait.analysis.gait.GAIT_SOURCES)."""
    if gait_source not in GAIT_SOURCES:
        raise QuadgaitError(f"gait_source must be one of {', '.join(GAIT_SOURCES)}, got {gait_source!r}")
    return source_columns(gait_source)["gait"]


def _check_common(df: Any, path: Any) -> None:
    if not isinstance(df, pd.DataFrame):
        raise QuadgaitError(f"expected a pandas DataFrame of sweep results, got {type(df).__name__}")
    if len(df) == 0:
        raise QuadgaitError("the sweep result has no rows")
    if path is not None and Path(path).suffix.lower() not in SUFFIXES:
        raise QuadgaitError(f"cannot save a plot as {str(path)!r}: use a {', '.join(SUFFIXES)} file")


def _apply_select(df: pd.DataFrame, select: Mapping[str, Any] | None,
                  exclude: tuple[str | None, ...]) -> tuple[pd.DataFrame, list[str], list[str]]:
    """Rows at the nearest value of each selected column; notes for the title."""
    notes, used = [], []
    if not select:
        return df, notes, used
    if not isinstance(select, Mapping):
        raise QuadgaitError(f"select must be a mapping {{column: value}}, got {type(select).__name__}")
    for name, value in select.items():
        col = resolve_column(df, name)
        if col in exclude:
            raise QuadgaitError(f"cannot select on {col!r}: it is plotted (as an axis or facet)")
        if col in used:
            raise QuadgaitError(f"column {col!r} selected twice")
        used.append(col)
        keys = _canon(df[col])
        if _is_numeric(df[col]):
            try:
                target = float(value)
            except (TypeError, ValueError):
                raise QuadgaitError(f"select {col!r}: {value!r} is not a number") from None
            uniq = np.unique(keys.dropna().to_numpy(np.float64))
            if not math.isfinite(target) or uniq.size == 0:
                raise QuadgaitError(f"select {col!r}: no value near {value!r}")
            nearest = float(uniq[np.argmin(np.abs(uniq - target))])
            df = df[(keys == nearest).to_numpy()]
            note = f"{_short(col)} = {_fmt(nearest)}"
            if not math.isclose(nearest, target, rel_tol=1e-6, abs_tol=1e-12):
                note += f" (nearest to {_fmt(target)})"
        else:
            df = df[(keys == str(value)).to_numpy()]
            if len(df) == 0:
                have = ", ".join(sorted(set(keys.dropna())))
                raise QuadgaitError(f"select {col!r}: no rows with value {value!r}; values: {have}")
            note = f"{_short(col)} = {value}"
        notes.append(note)
    return df, notes, used


def _work(df: pd.DataFrame, cols: list[str], gait_source: str = "footfall") -> pd.DataFrame:
    """A copy with canonical keys in ``cols``, the row gait (of ``gait_source``) in ``_gait``,
    the other source's gait and the contact flag when the table has them; rows lacking a key
    dropped."""
    w = df.copy()
    for c in cols:
        w[c] = _canon(w[c])
    w[_GAIT] = _gaits(w, _source_column(gait_source))
    other = _source_column("cpg" if gait_source == "footfall" else "footfall")
    if other in w.columns:
        w[_OTHER] = _gaits(w, other)
    if "gait_quality" in w.columns:
        q = w["gait_quality"].fillna("").astype(str)
        w[_FLAGGED] = q.str.contains("scuffing") | q.str.contains("stuttering")
    w = w.dropna(subset=cols)
    if len(w) == 0:
        raise QuadgaitError(f"no rows with values in {', '.join(cols)}")
    return w


def _mode(rows: pd.DataFrame, keys: list[str], column: str) -> pd.Series:
    counts = rows.groupby(keys + [column]).size().unstack(column, fill_value=0)
    return counts[[g for g in GAIT_NAMES if g in counts.columns]].idxmax(axis=1)  # tie order


def _aggregate(w: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Per distinct key: mode gait, row count, agreement, mean and SD of non-fell speeds; with
    both gaits, whether the two sources' mode gaits differ, and whether most rows' feet
    scuff or stutter."""
    rows = w.dropna(subset=[_GAIT])
    counts = rows.groupby(keys + [_GAIT]).size().unstack(_GAIT, fill_value=0)
    counts = counts[[g for g in GAIT_NAMES if g in counts.columns]]  # tie order
    out = pd.DataFrame({"gait": counts.idxmax(axis=1), "n": counts.sum(axis=1)})
    out["agreement"] = counts.max(axis=1) / out["n"]
    out["differs"] = False
    if _OTHER in rows.columns:
        other = _mode(rows.dropna(subset=[_OTHER]), keys, _OTHER).reindex(out.index)
        out["differs"] = (other.notna() & (other != out["gait"])).to_numpy()
    out["flagged"] = False
    if _FLAGGED in rows.columns:  # most of the cell's rows that did not fall
        standing = rows[rows[_GAIT] != "fell"]
        share = standing.groupby(keys)[_FLAGGED].mean().reindex(out.index)
        out["flagged"] = (share > 0.5).fillna(False).to_numpy(bool)
    if "speed_mps" in w.columns:
        moving = rows[rows[_GAIT] != "fell"]
        grouped = moving.groupby(keys)["speed_mps"]
        out["speed"] = grouped.mean().reindex(out.index)
        out["speed_sd"] = grouped.std(ddof=1).reindex(out.index)
    else:
        out["speed"] = np.nan
        out["speed_sd"] = np.nan
    return out


def _aggregation_notes(w: pd.DataFrame, used: Iterable[str]) -> list[str]:
    used = [c for c in used if c in w.columns]
    others = varied_columns(w, [c for c in _sweep_axes(w) if c not in set(used)])
    if used:
        # A column that is a function of the plotted ones (e.g. the seven speed parameters
        # of a speed-command axis) takes one value per cell: nothing is aggregated over it.
        keys = [_canon(w[c]) for c in used]
        others = [c for c in others if (_canon(w[c]).groupby(keys).nunique() > 1).any()]
    if not others:
        return []
    what = ", ".join(f"{_short(c)} ({_canon(w[c]).nunique()} values)" for c in others)
    return [f"aggregated over {what}: mode gait, mean speed"]


# --- axes --------------------------------------------------------------------------


def _geometric(v: np.ndarray) -> bool:
    if v.size < 3 or v[0] <= 0 or v[-1] / v[0] < 10:
        return False
    lin, log = np.diff(v), np.diff(np.log(v))
    return np.std(log) / np.mean(log) < np.std(lin) / np.mean(lin)


class _Axis:
    """One plotted axis: its distinct values, positions, cell edges and scale."""

    def __init__(self, col: str, keys: pd.Series):
        self.col = col
        self.label = axis_label(col)
        self.numeric = _is_numeric(keys)
        if self.numeric:
            self.values = np.unique(keys.dropna().to_numpy(np.float64))
            self.positions = self.values
        else:
            self.values = np.asarray(sorted(set(keys.dropna())), dtype=object)
            self.positions = np.arange(self.values.size, dtype=np.float64)
        self.log = self.numeric and _geometric(self.values)
        self.edges = self._edges()

    def __len__(self) -> int:
        return self.values.size

    def _edges(self) -> np.ndarray:
        p = self.positions
        if p.size == 1:
            half = 0.05 * abs(p[0]) if (self.numeric and p[0] != 0) else 0.5
            return np.array([p[0] - half, p[0] + half])
        q = np.log(p) if self.log else p
        mid = (q[1:] + q[:-1]) / 2
        e = np.concatenate([[2 * q[0] - mid[0]], mid, [2 * q[-1] - mid[-1]]])
        return np.exp(e) if self.log else e

    def _limits(self, cells: bool) -> tuple[float, float]:
        """The outer cell edges, or (points) the value range with a 3 % margin."""
        if cells or len(self) == 1:
            return self.edges[0], self.edges[-1]
        lo, hi = self.positions[0], self.positions[-1]
        if self.log:
            pad = (hi / lo) ** 0.03
            return lo / pad, hi * pad
        pad = 0.03 * (hi - lo)
        return lo - pad, hi + pad

    def index(self, keys: Iterable[Any]) -> np.ndarray:
        keys = list(keys)
        if self.numeric:
            return np.searchsorted(self.values, np.asarray(keys, np.float64))
        lookup = {v: i for i, v in enumerate(self.values)}
        return np.asarray([lookup[k] for k in keys], dtype=int)

    def position(self, keys: Iterable[Any]) -> np.ndarray:
        return self.positions[self.index(keys)]

    def decorate(self, ax, which: str, *, label: bool = True, ticklabels: bool = True,
                 limits: bool = True) -> None:
        axis = ax.xaxis if which == "x" else ax.yaxis
        if self.log:
            (ax.set_xscale if which == "x" else ax.set_yscale)("log")
        (ax.set_xlim if which == "x" else ax.set_ylim)(*self._limits(limits))
        if len(self) <= MAX_TICKS or not self.numeric:
            text = [_fmt(v) for v in self.values]
            kw = {}
            if which == "x" and (len(self) > 6 or max(map(len, text)) > 8):
                kw = {"rotation": 45, "ha": "right", "rotation_mode": "anchor"}
            (ax.set_xticks if which == "x" else ax.set_yticks)(self.positions, text, **kw)
            axis.set_minor_locator(NullLocator())
        if not ticklabels:
            ax.tick_params(axis=which, **{"labelbottom" if which == "x" else "labelleft": False})
        if label:
            (ax.set_xlabel if which == "x" else ax.set_ylabel)(self.label)


def _text_color(color: str) -> str:
    r, g, b, _ = to_rgba(color)
    return "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"


def _save(fig: Figure, path: Any) -> None:
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=150)  # format from the suffix (.png, .svg, .pdf)


def _legend(fig: Figure, gaits: list[str], extra: list[Any] = ()) -> None:
    handles = [Patch(facecolor=GAIT_COLORS[g], edgecolor="0.3", linewidth=0.5, label=g)
               for g in gaits] + list(extra)
    if handles:
        fig.legend(handles=handles, loc="outside right upper", title="gait", fontsize=8,
                   title_fontsize=9, frameon=False)


def _suptitle(fig: Figure, main: str, notes: list[str]) -> None:
    fig.suptitle("\n".join([main] + notes), fontsize=10)


# --- heatmap -----------------------------------------------------------------------


def heatmap(df: pd.DataFrame, x: str, y: str, *, facet: str | None = None,
            select: Mapping[str, Any] | None = None, path: str | Path | None = None,
            title: str | None = None, annotate: str = "speed", gait_source: str = "footfall",
            marks: bool = True) -> Figure:
    """Gait-phase diagram of a sweep over columns ``x`` and ``y`` (names or symbols).

    Each cell of the grid of distinct (x, y) values is coloured by its mode gait
    (``fell`` grey); the legend lists the gaits shown. With ``annotate="speed"`` the mean
    speed (m/s) is written in each cell when both axes have at most
    ``MAX_ANNOTATED`` values, else drawn as labelled contour lines; ``"none"`` omits it.

    ``facet``: one panel per value of this column (shared colours and legend).
    ``select``: ``{column: value}``, keep the rows at the nearest value of each column.
    Any other sweep column that still varies is aggregated over (mode gait, mean speed),
    and the title says so. Sparse scattered samples (most grid cells empty) are drawn
    as points instead of cells. ``path``: save as PNG, SVG or PDF by suffix.

    ``gait_source``: ``"footfall"`` colours by the footfall gait (column ``gait``),
    ``"cpg"`` by the neural gait (``cpg_gait``). With ``marks`` (and a table that has
    both gaits) a cell whose mode footfall and mode CPG gaits differ gets a cross in its
    upper left corner, and a cell where most rows' feet scuff or stutter
    (``gait_quality``) a red triangle in its upper right.
    """
    _check_common(df, path)
    if annotate not in ANNOTATE:
        raise QuadgaitError(f"annotate must be one of {', '.join(ANNOTATE)}, got {annotate!r}")
    xc, yc = resolve_column(df, x), resolve_column(df, y)
    if xc == yc:
        raise QuadgaitError(f"x and y are the same column {xc!r}")
    fc = None if facet is None else resolve_column(df, facet)
    if fc in (xc, yc):
        raise QuadgaitError(f"facet column {fc!r} is already plotted as an axis")
    sub, notes, selected = _apply_select(df, select, (xc, yc, fc))
    keys = [xc, yc] + ([fc] if fc else [])
    w = _work(sub, keys, gait_source)
    notes += _aggregation_notes(w, keys + selected)

    X, Y = _Axis(xc, w[xc]), _Axis(yc, w[yc])
    if fc is None:
        panels = [(None, w)]
    else:
        F = _Axis(fc, w[fc])
        if len(F) > MAX_FACETS:
            raise QuadgaitError(f"facet column {fc!r} has {len(F)} values (at most {MAX_FACETS}); "
                                "use select= or a coarser sweep")
        panels = [(v, w[(w[fc] == v).to_numpy()]) for v in F.values]
    tables = [(v, _aggregate(p, [yc, xc])) for v, p in panels]

    shown = set().union(*(set(t["gait"]) for _, t in tables))
    gaits = [g for g in GAIT_NAMES if g in shown]
    code = {g: i for i, g in enumerate(gaits)}
    cmap = ListedColormap([GAIT_COLORS[g] for g in gaits] or ["white"]).with_extremes(
        bad=(0.0, 0.0, 0.0, 0.0))
    norm = BoundaryNorm(np.arange(max(len(gaits), 1) + 1) - 0.5, max(len(gaits), 1))

    pairs = w[[xc, yc]].drop_duplicates()
    scatter = (X.numeric and Y.numeric and len(X) * len(Y) > 64
               and len(pairs) < 0.5 * len(X) * len(Y))
    has_speed = annotate == "speed" and any(t["speed"].notna().any() for _, t in tables)
    numbers = has_speed and not scatter and len(X) <= MAX_ANNOTATED and len(Y) <= MAX_ANNOTATED

    n = len(panels)
    ncols = n if n <= 4 else math.ceil(math.sqrt(n))
    nrows = math.ceil(n / ncols)
    if n == 1:
        size = (7.2, 5.0)
    else:
        size = (min(3.3 * ncols + 1.8, 20.0), min(2.9 * nrows + 1.0, 20.0))
    fig = Figure(figsize=size, layout="constrained")
    first = None
    empty = False
    fontsize = 8 if n == 1 else 6.5
    marked: set[str] = set()
    for i, (value, table) in enumerate(tables):
        ax = fig.add_subplot(nrows, ncols, i + 1, sharex=first, sharey=first)
        if first is None:
            first = ax
        ax.set_facecolor("white")
        ix = X.index(table.index.get_level_values(xc))
        iy = Y.index(table.index.get_level_values(yc))
        g = np.asarray([code[v] for v in table["gait"]], dtype=int)
        speed = table["speed"].to_numpy(np.float64)
        if scatter:
            ax.scatter(X.positions[ix], Y.positions[iy], c=[GAIT_COLORS[v] for v in table["gait"]],
                       s=min(60.0, max(12.0, 2400.0 / max(len(table), 1))), edgecolors="none")
            if has_speed:
                _tricontour(ax, X.positions[ix], Y.positions[iy], speed)
        else:
            grid = np.full((len(Y), len(X)), -1, dtype=int)
            grid[iy, ix] = g
            empty |= bool((grid < 0).any())
            lines = len(X) <= 30 and len(Y) <= 30
            ax.pcolormesh(X.edges, Y.edges, np.ma.masked_less(grid, 0), cmap=cmap, norm=norm,
                          shading="flat", edgecolors="white" if lines else "none",
                          linewidth=0.6 if lines else 0.0)
            sgrid = np.full((len(Y), len(X)), np.nan)
            sgrid[iy, ix] = speed
            if numbers:
                for cx, cy, gi, sp in zip(ix, iy, g, speed):
                    if math.isfinite(sp):
                        ax.text(X.positions[cx], Y.positions[cy], f"{sp:.2f}", ha="center",
                                va="center", fontsize=fontsize,
                                color=_text_color(GAIT_COLORS[gaits[gi]]))
            elif has_speed:
                _contour(ax, X.positions, Y.positions, sgrid)
            if marks:
                marked |= _marks(ax, X, Y, ix, iy, table)
        bottom = i + ncols >= n
        left = i % ncols == 0
        X.decorate(ax, "x", label=bottom, ticklabels=bottom, limits=not scatter)
        Y.decorate(ax, "y", label=left, ticklabels=left, limits=not scatter)
        if value is not None:
            ax.set_title(f"{_short(fc)} = {_fmt(value)}", fontsize=9)

    if has_speed:
        notes.append("numbers: mean speed (m/s)" if numbers else "contours: mean speed (m/s)")
    max_rows = max(int(t["n"].max()) for _, t in tables)
    if max_rows > 1:
        notes.append(f"cell gait: mode of up to {max_rows} rows")
    if empty:
        notes.append("blank: no data")
    which = "footfall gait" if gait_source == "footfall" else "CPG (neural) gait"
    main = title or (f"{which}: {_short(yc)} vs {_short(xc)}"
                     + (f", by {_short(fc)}" if fc else ""))
    _suptitle(fig, main, notes)
    extra = []
    if "differs" in marked:
        extra.append(Line2D([], [], marker="x", color="black", linestyle="none",
                            label=f"{'CPG' if gait_source == 'footfall' else 'footfall'} gait differs"))
    if "flagged" in marked:
        extra.append(Line2D([], [], marker="v", color=MARK_COLOR, linestyle="none", label="feet stutter / scuff"))
    _legend(fig, gaits, extra)
    _save(fig, path)
    return fig


def _marks(ax, X: _Axis, Y: _Axis, ix, iy, table: pd.DataFrame) -> set[str]:
    """Corner marks of the cells (see :func:`heatmap`); returns which kinds were drawn."""
    drawn = set()
    size = max(2.0, min(6.0, 120.0 / max(len(X), len(Y))))

    def corner(idx, axis: _Axis, side: float) -> np.ndarray:
        lo, hi = axis.edges[idx], axis.edges[idx + 1]
        f = 0.5 + side * 0.32
        if axis.log:  # the cell's corner as drawn: geometric between its edges
            return lo * (hi / lo) ** f
        return lo + f * (hi - lo)

    for kind, side, style in (("differs", -1.0, dict(marker="x", color="black")),
                              ("flagged", 1.0, dict(marker="v", color=MARK_COLOR))):
        m = table[kind].to_numpy(bool)
        if m.any():
            ax.plot(corner(ix[m], X, side), corner(iy[m], Y, 1.0), linestyle="none",
                    ms=size, mew=0.8, **style)
            drawn.add(kind)
    return drawn


def _levels(z: np.ndarray) -> np.ndarray | None:
    finite = z[np.isfinite(z)]
    if finite.size < 3 or finite.min() == finite.max():
        return None
    lv = MaxNLocator(6).tick_values(finite.min(), finite.max())
    lv = lv[(lv > finite.min()) & (lv < finite.max())]
    return lv if lv.size else None


def _contour(ax, xs: np.ndarray, ys: np.ndarray, z: np.ndarray) -> None:
    if xs.size < 2 or ys.size < 2:
        return
    levels = _levels(z)
    if levels is None:
        return
    cs = ax.contour(xs, ys, np.ma.masked_invalid(z), levels=levels, colors="black",
                    linewidths=0.8)
    ax.clabel(cs, fmt="%.2f", fontsize=7)


def _tricontour(ax, xs: np.ndarray, ys: np.ndarray, z: np.ndarray) -> None:
    ok = np.isfinite(z)
    levels = _levels(z)
    if ok.sum() < 6 or levels is None:
        return
    try:
        cs = ax.tricontour(xs[ok], ys[ok], z[ok], levels=levels, colors="black", linewidths=0.8)
    except (ValueError, RuntimeError):  # degenerate triangulation (collinear samples)
        return
    ax.clabel(cs, fmt="%.2f", fontsize=7)


# --- profile -----------------------------------------------------------------------


def profile(df: pd.DataFrame, x: str, *, select: Mapping[str, Any] | None = None,
            path: str | Path | None = None, title: str | None = None,
            gait_source: str = "footfall") -> Figure:
    """Gait and speed along one column ``x`` (name or symbol).

    Mean speed of the non-fell rows at each x as a line with a ±1 SD band over the
    replicate rows; markers and background bands coloured by the mode gait at each x
    (bands reach the midpoints between neighbouring values). Against ``speed_command``
    the commanded speed is drawn dashed. ``select``, ``gait_source`` and aggregation as in
    :func:`heatmap`.
    """
    _check_common(df, path)
    xc = resolve_column(df, x)
    sub, notes, selected = _apply_select(df, select, (xc,))
    w = _work(sub, [xc], gait_source)
    notes += _aggregation_notes(w, [xc] + selected)
    X = _Axis(xc, w[xc])
    table = _aggregate(w, [xc])
    i = X.index(table.index)
    pos = X.positions[i]
    mean = table["speed"].to_numpy(np.float64)
    sd = np.nan_to_num(table["speed_sd"].to_numpy(np.float64), nan=0.0)
    gaits_at = list(table["gait"])

    fig = Figure(figsize=(7.5, 3.8), layout="constrained")
    ax = fig.add_subplot()
    for k, g in zip(i, gaits_at):
        ax.axvspan(X.edges[k], X.edges[k + 1], facecolor=GAIT_COLORS[g], alpha=0.35,
                   linewidth=0, zorder=0)
    extra = []
    if np.isfinite(mean).any():
        ax.fill_between(pos, mean - sd, mean + sd, color="black", alpha=0.15, linewidth=0,
                        zorder=1)
        ax.plot(pos, mean, "-", color="black", linewidth=1.2, zorder=2)
        ok = np.isfinite(mean)
        ax.scatter(pos[ok], mean[ok], c=[GAIT_COLORS[g] for g, o in zip(gaits_at, ok) if o],
                   edgecolors="black", linewidths=0.7, s=40, zorder=3)
        low = np.nanmin(mean - sd)
        ax.set_ylim(bottom=min(0.0, low - 0.05 * abs(low)))
    if xc == SPEED_COMMAND:
        ax.plot(X.edges[[0, -1]], X.edges[[0, -1]], "--", color="0.35", linewidth=0.9, zorder=2)
        extra.append(Line2D([], [], linestyle="--", color="0.35", label="commanded"))
    X.decorate(ax, "x")
    ax.set_ylabel("speed (m/s), mean ± 1 SD")
    ax.axhline(0.0, color="0.5", linewidth=0.6, zorder=1)
    max_rows = int(table["n"].max())
    if max_rows > 1:
        notes.append(f"gait: mode of up to {max_rows} rows")
    shown = set(gaits_at)
    which = "footfall gait" if gait_source == "footfall" else "CPG (neural) gait"
    _suptitle(fig, title or f"{which} and speed along {_short(xc)}", notes)
    _legend(fig, [g for g in GAIT_NAMES if g in shown], extra)
    _save(fig, path)
    return fig
