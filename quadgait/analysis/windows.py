"""Windowed gait analysis along a run, and the gait transitions read from it.

A constant-parameter run has one gait; a ramp (:mod:`quadgait.workflows.ramp`) goes through several.
:func:`analyze_windows` cuts each set's recording into sliding windows (``window`` s long,
every ``hop`` s) and names the gait of each with :func:`quadgait.analysis.gait.analyze`, all windows of
a set in one vectorised call. A window needs ``min_strides`` regular strides for a name, 2 by
default here (3 for a whole run). A stride counts only when every leg's touchdown window around
it lies inside the recording, so two regular strides need about four strides of recording: 2 s
holds them at a walk (stride 0.5 s in this model) and six at a trot (0.3 s).

:func:`transitions` reads where the gait changes and stays changed: per set, the windows'
gait families (both walks are ``walk``; ``canter_left`` and ``canter_right`` are ``canter``,
so a lead change is not a transition) are run-length encoded, runs shorter than ``persist``
windows are dropped as flicker, and every boundary between the remaining runs of different
families is a transition. Its time is the start of the first window of the new run; the
command and the measured speed are that window's.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from quadgait._choices import LEGS
from quadgait.analysis import gait
from quadgait.analysis.naming import family

__all__ = ["WINDOW_S", "HOP_S", "WINDOW_MIN_STRIDES", "PERSIST", "family", "window_starts", "analyze_windows",
           "transitions"]

WINDOW_S = 2.0  # s: two whole strides need about four at a walk (stride 0.5 s), since a stride needs its legs' windows
HOP_S = 0.5  # s between window starts
WINDOW_MIN_STRIDES = 2  # regular strides a window needs for a name (a whole run needs gait.MIN_STRIDES)
PERSIST = 3  # windows in a row a gait must hold to count (with HOP_S: 1 s more than one window)

# The columns of a window table (quadgait.workflows.ramp) that are not the set's own values (its id, seed
# and axes): the schema of one row per analysis window.
WINDOW_COLUMNS = {
    "set_id", "replicate", "seed", "window", "t_start", "t_end", "time", "direction", "speed_command", "speed_mps",
    "gait", "family", "cpg_gait",
    "gait_quality", "phase_spread", "stride_period", "fell", "leg_reached",
    *(f"{p}_{leg}" for p in ("phase", "duty") for leg in LEGS),
}


def window_starts(n_samples: int, dt: float, window: float = WINDOW_S, hop: float = HOP_S) -> np.ndarray:
    """Start sample of every whole window of ``window`` s, one every ``hop`` s, in ``n_samples``."""
    if not (window > 0 and hop > 0):
        raise ValueError("window and hop must be positive")
    width, step = int(round(window / dt)), max(1, int(round(hop / dt)))
    if width > n_samples:
        return np.zeros(0, np.int64)
    return np.arange(0, n_samples - width + 1, step, dtype=np.int64)


def _slices(a: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """[T, ...] -> [W, width, ...]: the windows of one set's series."""
    view = np.lib.stride_tricks.sliding_window_view(a, width, axis=0)  # [T - width + 1, ..., width]
    return np.moveaxis(view[starts], -1, 1)


def analyze_windows(contacts, dt: float, *, t0: float = 0.0, window: float = WINDOW_S, hop: float = HOP_S,
                    trunk_pos=None, trunk_quat=None, loads=None, swing=None, leg_length=gait.LEG_LENGTH,
                    fell_time=None, min_strides: int = WINDOW_MIN_STRIDES, **thresholds) -> dict[str, Any]:
    """The gait of every sliding window of every set.

    contacts [B, T, 4] (or [T, 4]) sampled every ``dt`` s from time ``t0``; the optional series as in
    :func:`quadgait.analysis.gait.analyze`. ``fell_time`` [B] (s, NaN: never): windows ending after it are
    named ``fell``. ``leg_length``: scalar or [B]. Returns columns of equal length (one row per
    window, sets in order, windows in time): ``set``, ``window``, ``t_start``, ``t_end`` and every
    field of the analysis (``gait``, ``cpg_gait``, ``speed``, ``phase`` [.., 4], ``duty`` [.., 4], ...).
    """
    c = gait._as_batch(contacts)  # [B, T, 4], checked
    B, T, _ = c.shape
    width = int(round(window / dt))
    starts = window_starts(T, dt, window, hop)
    W = len(starts)
    fell_at = np.full(B, np.nan) if fell_time is None else np.asarray(fell_time, float).reshape(B)
    legs = np.broadcast_to(np.asarray(leg_length, float), (B,))
    series = {k: None if v is None else np.asarray(v).reshape(c.shape[:2] + np.shape(v)[-1:])  # [B, T, ...]
              for k, v in {"trunk_pos": trunk_pos, "trunk_quat": trunk_quat, "loads": loads, "swing": swing}.items()}
    t_start = t0 + starts * dt
    t_end = t_start + width * dt
    columns: dict[str, list[np.ndarray]] = {}
    for b in range(B):
        if W == 0:
            break
        fell = t_end > fell_at[b] if np.isfinite(fell_at[b]) else np.zeros(W, bool)
        kw = {k: None if v is None else _slices(v[b], starts, width) for k, v in series.items()}
        a = gait.analyze(_slices(c[b], starts, width), dt, leg_length=legs[b], fell=fell,
                         min_strides=min_strides, **kw, **thresholds)
        rows = {"set": np.full(W, b), "window": np.arange(W), "t_start": t_start, "t_end": t_end}
        rows.update({f.name: getattr(a, f.name) for f in dataclasses.fields(a)})
        for k, v in rows.items():
            columns.setdefault(k, []).append(np.asarray(v))
    if not columns:
        return {"set": np.zeros(0, np.int64), "window": np.zeros(0, np.int64), "t_start": np.zeros(0),
                "t_end": np.zeros(0), "gait": np.zeros(0, "<U1")}
    return {k: np.concatenate(v) for k, v in columns.items()}


def transitions(families: np.ndarray, persist: int = PERSIST) -> list[tuple[int, str, str]]:
    """Where a sequence of window families changes and stays changed: ``(index, from, to)``.

    ``fell`` and ``irregular`` windows break no run and start none: they are skipped. Runs of
    fewer than ``persist`` windows are dropped as flicker; each boundary between the remaining
    runs with different families is a transition at the first window of the new run.
    """
    if persist < 1:
        raise ValueError("persist must be at least 1")
    keep = [(i, f) for i, f in enumerate(families) if f not in ("fell", "irregular", "")]
    runs: list[list[Any]] = []  # [family, first index, length]
    for i, f in keep:
        if runs and runs[-1][0] == f:
            runs[-1][2] += 1
        else:
            runs.append([f, i, 1])
    stable = [r for r in runs if r[2] >= persist]
    merged: list[list[Any]] = []
    for r in stable:
        if merged and merged[-1][0] == r[0]:
            continue  # the same family again after dropped flicker: no transition
        merged.append(r)
    return [(merged[k][1], merged[k - 1][0], merged[k][0]) for k in range(1, len(merged))]
