"""Footfalls and strides: debounced contacts as run-length signals, touchdowns, and stride phases.

Steps 1-4 of :mod:`quadgait.analysis.gait`'s method: the persistence filter (:func:`debounce`), toe
scuffs (:func:`drop_scuffs`), the CPG's stance phases as a reference (:func:`contact_marks`), and
each stride's touchdown phases (:func:`stride_phases`). Signals are handled as runs (start, length,
value) after one pass over the samples.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from quadgait.analysis.naming import (
    DEBOUNCE_S,
    MIN_STANCE_S,
    THRESHOLDS,
    Thresholds,
    _circ_stats,
    _wrap01,
)


# --- run-length signals -----------------------------------------------------------
class _Runs(NamedTuple):
    """A bool signal [N, T] as its runs, in row-major order (each row starts a run).

    row, pos, length: int64 [R] (row index, first sample in the row, samples); value:
    bool [R]. Neighbouring runs of one row have different values once merged.
    """

    row: np.ndarray
    pos: np.ndarray
    length: np.ndarray
    value: np.ndarray
    n_rows: int
    T: int

    def flat_start(self):
        return self.row * self.T + self.pos

    def inside(self):
        """Runs not cut by the start or the end of the recording."""
        return (self.pos > 0) & (self.pos + self.length < self.T)

    def with_values(self, value) -> _Runs:
        """New values for the runs, neighbours of equal value in a row merged."""
        value = np.asarray(value, bool)
        if value.size == 0:
            return self._replace(value=value)
        new = np.ones(value.size, bool)
        new[1:] = (value[1:] != value[:-1]) | (self.row[1:] != self.row[:-1])
        first = np.flatnonzero(new)
        return _Runs(self.row[first], self.pos[first], np.add.reduceat(self.length, first),
                     value[first], self.n_rows, self.T)

    def decode(self):
        """The dense bool signal [N, T]."""
        return np.repeat(self.value, self.length).reshape(self.n_rows, self.T)


def _encode(x) -> _Runs:
    """Runs of the rows of a 2-D bool array [N, T]."""
    x = np.ascontiguousarray(x, dtype=bool)
    N, T = x.shape
    if x.size == 0:
        e = np.zeros(0, np.int64)
        return _Runs(e, e, e, np.zeros(0, bool), N, T)
    st = np.empty_like(x)
    st[:, 0] = True
    np.not_equal(x[:, 1:], x[:, :-1], out=st[:, 1:])
    starts = np.flatnonzero(st)
    return _Runs(starts // T, starts % T, np.diff(np.append(starts, x.size)),
                 x.reshape(-1)[starts], N, T)


def _samples(duration, dt):
    """A duration in whole samples (rounded up)."""
    return int(math.ceil(duration / dt - 1e-9))


def _debounce_runs(r: _Runs, n: int) -> _Runs:
    """Persistence filter (see :func:`debounce`) of runs, ``n`` samples."""
    if n <= 1 or r.value.size == 0:
        return r
    R = r.value.size
    idx = np.arange(R)
    long_run = r.length >= n
    last = np.maximum.accumulate(np.where(long_run, idx, -1))
    nxt = np.minimum.accumulate(np.where(long_run, idx, R)[::-1])[::-1]
    last_c, nxt_c = np.maximum(last, 0), np.minimum(nxt, R - 1)
    use_last = (last >= 0) & (r.row[last_c] == r.row)
    use_next = ~use_last & (nxt < R) & (r.row[nxt_c] == r.row)
    src = np.where(use_last, last_c, np.where(use_next, nxt_c, idx))
    return r.with_values(r.value[src])


def _drop_short_contacts(r: _Runs, n: int) -> _Runs:
    """Contact runs shorter than ``n`` samples become swing (see :func:`drop_scuffs`)."""
    if n <= 1 or r.value.size == 0:
        return r
    return r.with_values(r.value & ~((r.length < n) & r.inside()))


class _Quality(NamedTuple):
    """Per row [N]: scuffs and stutters in whole CPG phases, and the whole CPG phases."""

    scuffs: np.ndarray
    stutters: np.ndarray
    whole_stances: np.ndarray
    whole_swings: np.ndarray


def _against_cpg(r: _Runs, stance: _Runs):
    """Masks over the runs of ``r``: scuffs (contacts lying wholly inside one CPG swing),
    stutters (gaps lying strictly inside one CPG stance, so that the contacts on both sides
    touch that stance), and whether the CPG phase holding the run is whole (not cut by the
    recording's ends). Runs cut by the recording's ends are neither scuff nor stutter."""
    if r.value.size == 0:
        z = np.zeros(0, bool)
        return z, z, z
    s_start = stance.flat_start()
    a = r.flat_start()
    k = np.searchsorted(s_start, a, side="right") - 1
    s_end = s_start[k] + stance.length[k]
    in_one_phase = r.inside() & (s_end >= a + r.length)
    scuff = in_one_phase & r.value & ~stance.value[k]
    stutter = in_one_phase & ~r.value & stance.value[k] & (s_start[k] < a) & (a + r.length < s_end)
    return scuff, stutter, stance.inside()[k]


def _cpg_clean(r: _Runs, stance: _Runs) -> tuple[_Runs, _Quality]:
    """Footfalls read against the CPG's rhythm (module docstring, "The neural gait and
    contact quality"): a scuff becomes swing, a stutter is filled (one footfall)."""
    N = r.n_rows
    count = lambda rows: np.bincount(rows, minlength=N)  # noqa: E731
    whole = stance.inside()  # the rates count whole CPG phases, and the marks inside them
    scuff, stutter, in_whole = _against_cpg(r, stance)
    cleaned = r.with_values((r.value & ~scuff) | stutter) if r.value.size else r
    return cleaned, _Quality(count(r.row[scuff & in_whole]), count(r.row[stutter & in_whole]),
                             count(stance.row[stance.value & whole]), count(stance.row[~stance.value & whole]))


class ContactMarks(NamedTuple):
    """Where one set's feet scuff and stutter, per leg LF, LH, RF, RH: arrays [n, 2] of
    (start, duration) in s from the first sample (see :func:`contact_marks`)."""

    scuffs: tuple
    stutters: tuple


def contact_marks(contacts, swing, dt, thresholds: Thresholds | None = None) -> ContactMarks:
    """The scuffs (contacts wholly inside one CPG swing) and stutters (lifts wholly inside one
    CPG stance) of one set's debounced contacts [T, 4], read against its CPG swing phases."""
    th = thresholds or THRESHOLDS
    c, s = _as_batch(contacts), _as_batch(swing, "swing")
    if c.shape[0] != 1 or s.shape != c.shape:
        raise ValueError(f"contact_marks takes one set: contacts and swing [T, 4], got {c.shape}, {s.shape}")
    n = _samples(th.debounce_s, dt)
    r = _debounce_runs(_encode(c[0].T), n)
    scuff, stutter, _ = _against_cpg(r, _debounce_runs(_encode(~s[0].T), n))

    def per_leg(mask):
        return tuple(np.stack([r.pos[mask & (r.row == j)] * dt, r.length[mask & (r.row == j)] * dt], axis=1)
                     for j in range(4))

    return ContactMarks(per_leg(scuff), per_leg(stutter))


def debounce(contacts, dt, min_duration=DEBOUNCE_S):
    """Persistence filter along the last axis: ignore runs shorter than min_duration s.

    The state only switches at the start of a run (of contact or of no contact) at
    least ``min_duration`` long; shorter runs take the state of the last such long run
    (before the first long run of a row: the first one's; a row without any long run is
    kept as it is). Long runs keep their edges exactly, and a burst of short flickers
    never adds up to a step. Returns a new bool array of the same shape.
    """
    c = np.asarray(contacts, dtype=bool)
    if c.ndim == 0 or c.size == 0:
        return c.copy()
    r = _encode(c.reshape(-1, c.shape[-1]))
    return _debounce_runs(r, _samples(min_duration, dt)).decode().reshape(c.shape)


def drop_scuffs(contacts, dt, min_stance=MIN_STANCE_S):
    """Contact runs shorter than ``min_stance`` s become swing (toe scuffs are not footfalls).

    Works along the last axis; a run cut by the start or end of the recording is kept.
    """
    c = np.asarray(contacts, dtype=bool)
    if c.ndim == 0 or c.size == 0:
        return c.copy()
    r = _encode(c.reshape(-1, c.shape[-1]))
    return _drop_short_contacts(r, _samples(min_stance, dt)).decode().reshape(c.shape)


def _cpg_runs(stance4, dt, debounce_s):
    """The CPG's stance phases [4, B, T] as runs, debounced like the contacts: the swing
    flag flickers for a few ms around its switches (docs/gait_analysis.md)."""
    legs, B, T = stance4.shape
    return _debounce_runs(_encode(stance4.reshape(legs * B, T)), _samples(debounce_s, dt))


def _footfall_runs(c4, dt, debounce_s, min_stance_s, cpg=None):
    """The footfalls gait analysis reads, as runs of rows leg * B + set: debounced, read
    against the CPG's stance runs ``cpg`` when given (scuffs dropped, stutters joined),
    then contacts shorter than ``min_stance_s`` dropped. Returns (runs, quality or None)."""
    rows = (c4.shape[0] * c4.shape[1], c4.shape[2])
    r = _debounce_runs(_encode(c4.reshape(rows)), _samples(debounce_s, dt))
    quality = None
    if cpg is not None:
        r, quality = _cpg_clean(r, cpg)
    return _drop_short_contacts(r, _samples(min_stance_s, dt)), quality


def _touchdown_lists(r: _Runs, B: int):
    """Per leg, the (set, sample) of each touchdown (a contact run after the first sample)."""
    td = r.value & (r.pos > 0)
    rows, t = r.row[td], r.pos[td]
    leg = rows // max(B, 1)
    out = []
    for j in range(4):
        m = leg == j
        out.append((rows[m] - j * B, t[m]))
    return out


# --- strides ----------------------------------------------------------------------
class Strides(NamedTuple):
    """Per-stride table of a batch, padded to [B, K] (K = most strides in a set).

    start: LF touchdown time of the stride (s), NaN padding; period: its length (s);
    phase [B, K, 4]: each leg's touchdown phase in the stride (LF = 0; NaN when the leg
    has no touchdown in its window, or padding); regular [B, K]: complete stride with
    exactly one footfall of every leg; complete [B, K]: every leg's window lies inside
    the recording.
    """

    start: np.ndarray
    period: np.ndarray
    phase: np.ndarray
    regular: np.ndarray
    complete: np.ndarray


def _stride_table(tds, B, T):
    """Flat per-stride table from per-leg touchdowns ``tds`` [(set, sample)] x 4, sorted.

    Returns dict with, per LF stride k (sorted by set): set index ``b``, local start
    ``s`` and period ``P`` (samples), ``phase`` [K, 4], ``count`` [K, 4], ``complete``
    [K], ``regular`` [K] (see the module docstring, step 3).
    """
    span = 4 * (T + 1)  # global time = b * span + T + t: windows never reach another set
    g = [b * float(span) + T + t for b, t in tds]
    b0, t0 = tds[0]
    same = b0[1:] == b0[:-1]
    sb = b0[:-1][same]
    s = t0[:-1][same].astype(float)
    P = (t0[1:][same] - s).astype(float)
    K = sb.size
    base = sb * float(span) + T
    gs = base + s

    phase = np.full((K, 4), np.nan)
    phase[:, 0] = 0.0
    count = np.ones((K, 4), dtype=np.int64)
    complete = np.ones(K, dtype=bool)
    if K == 0:
        return dict(b=sb, s=s, P=P, phase=phase, count=count, complete=complete,
                    regular=complete.copy())
    for j in (1, 2, 3):
        gj = g[j]
        # First estimate of the leg's mean phase: every touchdown inside an LF stride.
        k = np.searchsorted(gs, gj, side="right") - 1
        kc = np.clip(k, 0, K - 1)
        ok = (k >= 0) & (gj < gs[kc] + P[kc])
        ph = (gj[ok] - gs[kc[ok]]) / P[kc[ok]]
        mu = _circ_stats(sb[kc[ok]], ph, B)[0][sb]
        # Then one window of one stride centred on that mean phase, per stride.
        finite = np.isfinite(mu)
        lo = gs + (np.where(finite, mu, 0.0) - 0.5) * P
        hi = lo + P
        i0 = np.searchsorted(gj, lo, side="left")
        i1 = np.searchsorted(gj, hi, side="left")
        cnt = np.where(finite, i1 - i0, 0)
        if gj.size:
            first = gj[np.clip(i0, 0, gj.size - 1)]
            phase[:, j] = np.where(cnt > 0, _wrap01((first - gs) / P), np.nan)
        count[:, j] = cnt
        complete &= ~finite | ((lo - base >= 0) & (hi - base <= T - 1))
    regular = complete & np.all(count == 1, axis=1)
    return dict(b=sb, s=s, P=P, phase=phase, count=count, complete=complete,
                regular=regular)


def _as_batch(contacts, what="contacts"):
    c = np.asarray(contacts)
    if c.ndim == 2:
        c = c[None]
    if c.ndim != 3 or c.shape[-1] != 4:
        raise ValueError(f"{what} must be [T, 4] or [B, T, 4], got {np.shape(contacts)}")
    return c.astype(bool, copy=False)


def _legs_first(c):
    """[B, T, 4] -> contiguous [4, B, T]."""
    return np.ascontiguousarray(np.moveaxis(c, -1, 0))


def stride_phases(contacts, dt, *, swing=None, thresholds: Thresholds | None = None) -> Strides:
    """Per-stride touchdown phases of each leg relative to LF (see :class:`Strides`).

    ``contacts`` [T, 4] or [B, T, 4]; ``swing`` (the CPG's swing phases, same shape):
    read the footfalls against them as :func:`analyze` does. The result always has a
    leading batch axis.
    """
    th = THRESHOLDS if thresholds is None else thresholds
    debounce_s, min_stance_s = th.debounce_s, th.min_stance_s
    c = _as_batch(contacts)
    B, T, _ = c.shape
    cpg = None if swing is None else _cpg_runs(~_legs_first(_as_batch(swing, "swing")), dt, debounce_s)
    r, _ = _footfall_runs(_legs_first(c), dt, debounce_s, min_stance_s, cpg)
    tab = _stride_table(_touchdown_lists(r, B), B, T)
    sb = tab["b"]
    first = np.searchsorted(sb, np.arange(B))
    rank = np.arange(sb.size) - first[sb]
    K = int(rank.max()) + 1 if sb.size else 0
    start = np.full((B, K), np.nan)
    period = np.full((B, K), np.nan)
    phase = np.full((B, K, 4), np.nan)
    regular = np.zeros((B, K), dtype=bool)
    complete = np.zeros((B, K), dtype=bool)
    start[sb, rank] = tab["s"] * dt
    period[sb, rank] = tab["P"] * dt
    phase[sb, rank] = tab["phase"]
    regular[sb, rank] = tab["regular"]
    complete[sb, rank] = tab["complete"]
    return Strides(start, period, phase, regular, complete)

