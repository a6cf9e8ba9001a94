"""The cells of a sweep's gait-phase diagrams: columns resolved, rows keyed and aggregated, axes laid out.

What :func:`quadgait.viz.heatmap.heatmap` and :func:`~quadgait.viz.heatmap.profile` draw,
computed apart from the drawing so that the explorer page (:mod:`quadgait.explorer.data`)
shows the same cells, gaits, marks, axes and notes as the figures:

- :func:`resolve_column`, :func:`axis_label`, :func:`short_name`, :func:`format_value`:
  a column from its readable name or paper symbol, and how it is labelled.
- :func:`select_rows` keeps the rows at the nearest value of selected columns;
  :func:`work_table` keys the rows on the plotted columns and adds their gait
  (:data:`GAIT_COLUMN`); :func:`aggregate` reduces them to one row per cell;
  :func:`aggregation_notes` says what a cell aggregates over.
- :class:`Axis`: one plotted axis's distinct values, positions, cell edges and scale;
  :func:`contour_levels`: the mean-speed contour levels of a grid.

Rules (those of both plots):

- Columns are named by readable name or paper symbol (``"k2"``, ``"s"``, ``"T_r"``,
  resolved with :func:`quadgait.model.params.resolve_name`); body parameters, ``speed_command``
  and any other column of the frame are used as they are.
- ``gait_source="footfall"`` (default) takes the footfall gait (column ``gait``),
  ``"cpg"`` the CPG's neural gait (``cpg_gait``).
- A row flagged ``fell`` or ``diverged`` counts as gait ``fell``.
- The gait of a cell is the mode over its rows (replicate seeds and every column not
  plotted); ties go to the gait first in :data:`quadgait.analysis.gait.GAIT_NAMES` (named gaits
  before ``standing``, ``irregular`` and ``fell``), and the tied gaits are kept beside it (the
  profile draws a tie as a tie).
- The speed of a cell is the mean ``speed_mps`` of its rows that did not fall (m/s);
  NaN when all fell.
- Parameter values are compared as float32 shortest decimals (as the simulator holds
  them), so 0.04 and float32(0.04) are one grid value.
- A numeric axis lies at its true values with cell edges at the midpoints between
  neighbours (non-uniform grids are fine); a positive axis spaced geometrically over a
  decade or more has a log scale. Text columns are categorical.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from quadgait.analysis.gait import GAIT_NAMES, GAIT_SOURCES, source_columns
from quadgait.body import BODY_PARAMETERS
from quadgait.errors import ParameterError, QuadgaitError
from quadgait.model.params import PARAMETER_INFO, resolve_name

__all__ = [
    "SPEED_COMMAND",
    "GAIT_COLUMN",
    "resolve_column",
    "axis_label",
    "short_name",
    "format_value",
    "varied_columns",
    "select_rows",
    "work_table",
    "aggregate",
    "aggregation_notes",
    "Axis",
    "contour_levels",
]

SPEED_COMMAND = "speed_command"
# The column of a work_table() that holds each row's gait (of the plotted source; "fell" where it fell).
GAIT_COLUMN = "_gait"
_OTHER = "_other_gait"
_FLAGGED = "_contact_flag"
_OTHER_UNITS = {"speed_mps": "m/s", "stride_period": "s", SPEED_COMMAND: "m/s"}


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


def short_name(col: str) -> str:
    """A parameter's paper symbol (``"k2"``), any other column as it is (titles and notes)."""
    return PARAMETER_INFO[col].symbol if col in PARAMETER_INFO else col


def format_value(v: Any) -> str:
    """A value as tick labels and notes write it: floats to 4 significant digits, others as ``str``."""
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


def select_rows(df: pd.DataFrame, select: Mapping[str, Any] | None,
                exclude: tuple[str | None, ...]) -> tuple[pd.DataFrame, list[str], list[str]]:
    """The rows of ``df`` at the nearest value of each column of ``select`` (``{column: value}``),
    the notes for the title (``"s = 1.8 (nearest to 1.85)"``) and the selected columns.

    A column in ``exclude`` (the plotted ones) cannot be selected on; text columns match exactly.
    """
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
            note = f"{short_name(col)} = {format_value(nearest)}"
            if not math.isclose(nearest, target, rel_tol=1e-6, abs_tol=1e-12):
                note += f" (nearest to {format_value(target)})"
        else:
            df = df[(keys == str(value)).to_numpy()]
            if len(df) == 0:
                have = ", ".join(sorted(set(keys.dropna())))
                raise QuadgaitError(f"select {col!r}: no rows with value {value!r}; values: {have}")
            note = f"{short_name(col)} = {value}"
        notes.append(note)
    return df, notes, used


def work_table(df: pd.DataFrame, cols: list[str], gait_source: str = "footfall") -> pd.DataFrame:
    """A copy of ``df`` keyed for :func:`aggregate`: canonical keys (float32 shortest decimals) in
    ``cols``, the row gait (of ``gait_source``, ``fell`` where the row fell or diverged) in
    :data:`GAIT_COLUMN`, the other source's gait and the contact flag when the table has them; rows
    lacking a key dropped. QuadgaitError for an unknown gait source or gait name, or no rows left."""
    w = df.copy()
    for c in cols:
        w[c] = _canon(w[c])
    w[GAIT_COLUMN] = _gaits(w, _source_column(gait_source))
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


def aggregate(w: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """One row per distinct value of ``keys`` (the cells) of a :func:`work_table`: columns ``gait``
    (the mode), ``n`` (rows), ``agreement`` (the mode's share), ``tied`` (the gaits that share the
    mode's count, in tie order: one gait where there is no tie), ``fell`` (rows that fell), ``speed``
    and ``speed_sd`` (mean and SD of the non-fell speeds); ``differs`` (the two sources' mode gaits
    differ, when the table has both) and ``flagged`` (most non-fell rows' feet scuff or stutter)."""
    rows = w.dropna(subset=[GAIT_COLUMN])
    counts = rows.groupby(keys + [GAIT_COLUMN]).size().unstack(GAIT_COLUMN, fill_value=0)
    counts = counts[[g for g in GAIT_NAMES if g in counts.columns]]  # tie order
    out = pd.DataFrame({"gait": counts.idxmax(axis=1), "n": counts.sum(axis=1)})
    out["agreement"] = counts.max(axis=1) / out["n"]
    top = counts.to_numpy() == counts.max(axis=1).to_numpy()[:, None]
    out["tied"] = [tuple(counts.columns[row]) for row in top]
    out["fell"] = counts["fell"] if "fell" in counts.columns else 0
    out["differs"] = False
    if _OTHER in rows.columns:
        other = _mode(rows.dropna(subset=[_OTHER]), keys, _OTHER).reindex(out.index)
        out["differs"] = (other.notna() & (other != out["gait"])).to_numpy()
    out["flagged"] = False
    if _FLAGGED in rows.columns:  # most of the cell's rows that did not fall
        standing = rows[rows[GAIT_COLUMN] != "fell"]
        share = standing.groupby(keys)[_FLAGGED].mean().reindex(out.index)
        out["flagged"] = (share > 0.5).fillna(False).to_numpy(bool)
    if "speed_mps" in w.columns:
        moving = rows[rows[GAIT_COLUMN] != "fell"]
        grouped = moving.groupby(keys)["speed_mps"]
        out["speed"] = grouped.mean().reindex(out.index)
        out["speed_sd"] = grouped.std(ddof=1).reindex(out.index)
    else:
        out["speed"] = np.nan
        out["speed_sd"] = np.nan
    return out


def aggregation_notes(w: pd.DataFrame, used: Iterable[str]) -> list[str]:
    """The title note naming the sweep columns that vary within a cell of the ``used`` columns
    (``"aggregated over b (3 values): mode gait, mean speed"``), or none."""
    used = [c for c in used if c in w.columns]
    others = varied_columns(w, [c for c in _sweep_axes(w) if c not in set(used)])
    if used:
        # A column that is a function of the plotted ones (e.g. the seven speed parameters
        # of a speed-command axis) takes one value per cell: nothing is aggregated over it.
        keys = [_canon(w[c]) for c in used]
        others = [c for c in others if (_canon(w[c]).groupby(keys).nunique() > 1).any()]
    if not others:
        return []
    what = ", ".join(f"{short_name(c)} ({_canon(w[c]).nunique()} values)" for c in others)
    return [f"aggregated over {what}: mode gait, mean speed"]


# --- axes --------------------------------------------------------------------------


def _geometric(v: np.ndarray) -> bool:
    if v.size < 3 or v[0] <= 0 or v[-1] / v[0] < 10:
        return False
    lin, log = np.diff(v), np.diff(np.log(v))
    return np.std(log) / np.mean(log) < np.std(lin) / np.mean(lin)


class Axis:
    """One plotted axis of column ``col`` from its keys (a :func:`work_table` column).

    ``values``: the distinct keys (sorted); ``positions``: where they are drawn (the values
    themselves, or 0, 1, ... for a text column); ``edges``: the cell edges (midpoints between
    neighbours, geometric on a log axis); ``log``: a log scale; ``label``: :func:`axis_label`.
    """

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

    def limits(self, cells: bool) -> tuple[float, float]:
        """The axis limits: the outer cell edges (``cells``), or for points the value range with a 3 % margin."""
        if cells or len(self) == 1:
            return self.edges[0], self.edges[-1]
        lo, hi = self.positions[0], self.positions[-1]
        if self.log:
            pad = (hi / lo) ** 0.03
            return lo / pad, hi * pad
        pad = 0.03 * (hi - lo)
        return lo - pad, hi + pad

    def index(self, keys: Iterable[Any]) -> np.ndarray:
        """The index into ``values`` of each key."""
        keys = list(keys)
        if self.numeric:
            return np.searchsorted(self.values, np.asarray(keys, np.float64))
        lookup = {v: i for i, v in enumerate(self.values)}
        return np.asarray([lookup[k] for k in keys], dtype=int)

    def position(self, keys: Iterable[Any]) -> np.ndarray:
        """The drawn position of each key."""
        return self.positions[self.index(keys)]


# --- contours --------------------------------------------------------------------


def contour_levels(z: np.ndarray) -> np.ndarray | None:
    """The mean-speed contour levels of grid ``z`` (NaN: no data): up to six round values strictly
    inside its range, None where there are none (fewer than three finite values, or all one)."""
    finite = z[np.isfinite(z)]
    if finite.size < 3 or finite.min() == finite.max():
        return None
    lv = MaxNLocator(6).tick_values(finite.min(), finite.max())
    lv = lv[(lv > finite.min()) & (lv < finite.max())]
    return lv if lv.size else None


