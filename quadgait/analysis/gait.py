"""Footfall-based gait analysis after Hildebrand, batched and vectorised in NumPy.

Legs are always ordered 0 LF, 1 LH, 2 RF, 3 RH (left fore, left hind, right fore,
right hind) in every array.

Method (see docs/model.md, "Gait names", and docs/gait_analysis.md)
-------------------------------------------------------------------
1. Debounce. Runs of contact or of no contact shorter than ``DEBOUNCE_S`` are chatter:
   the contact state only switches at the start of a run at least that long, so short
   runs take the state of the run before them (persistence filter, :func:`debounce`).
   A touchdown bounce (short contact, short gap, long contact) is thus registered at
   the start of the long contact; a flicker burst never adds up to a step.
   Then contacts shorter than ``MIN_STANCE_S`` (toe scuffs in mid-swing) become swing
   (:func:`drop_scuffs`).
2. Touchdown = False -> True transition of the debounced contact (a contact already
   present at the first sample is not a touchdown).
3. Strides run from one LF touchdown to the next. For each stride and each other leg the
   touchdown phase is ``(t_touchdown - t_LF) / stride`` in [0, 1). The touchdown is
   looked for in a one-stride window centred on that leg's mean phase (a first estimate
   from all its touchdowns), so a leg landing together with LF is not split between two
   strides by timing jitter. A stride is *complete* when every such window lies inside
   the recording, *regular* when each leg lands exactly once in its window, *odd*
   otherwise (a missed or extra footfall). Only regular strides give phases.
4. Per set: ``phase`` = circular mean of the regular strides' phases (LF = 0),
   ``phase_spread`` = mean over LH, RF, RH of (1 - mean resultant length) of their
   per-stride phases (0 = the same phases every stride, 1 = uniformly scattered),
   ``duty`` = stance fraction of each leg over the span of LF strides (the whole
   recording when there is no stride).
5. Names, in this order:
   - ``fell``: flagged by the simulator (overrides everything).
   - ``standing``: no leg ever lifts off (always in contact, never in contact, or a
     single settle-in touchdown): the animal is not stepping.
   - ``irregular``: stepping but no stable pattern: fewer than ``min_strides`` regular
     strides, ``phase_spread > PHASE_SPREAD_MAX``, more than ``MAX_ODD_FRACTION`` of the
     complete strides odd, or mean phases that match no name below.
   - otherwise the mean phases are named by :func:`classify`. Two legs land *together*
     when their phases are closer than ``TOGETHER`` (circular). The four legs fall into
     groups of legs landing together (transitive), i.e. 1-4 beats. A pair (fore pair
     LF/RF, hind pair LH/RH) is *symmetric* when its two legs are half a stride apart,
     0.5 +/- ``SYMMETRY_TOL``. The lead of a pair is the leg landing second, i.e. the
     one landing less than half a stride after the other.

     ====  ========================================================  ===============
     beats rule                                                      name
     ====  ========================================================  ===============
     1     all four together                                          pronk
     2     diagonal pairs together, pairs symmetric                   trot
     2     same-side pairs together, pairs symmetric                  pace
     2     fore pair together, hind pair together                     bound
     3     one diagonal pair together; lead = fore landing second     canter_<lead>
     3     hind pair together (fores apart)                           half_bound
     4     fore and hind footfalls alternate in the sequence, and     walk_lateral /
           both pairs symmetric; LF followed by RH = lateral          walk_diagonal
           (LH, LF, RH, RF), LF followed by LH = diagonal
           (LH, RF, RH, LF)
     4     both fores consecutive and both hinds consecutive in the   gallop_<kind>_
           sequence, not both pairs symmetric; lead = fore landing    <lead>
           second; transverse when the hind lead is on the same side,
           rotary when opposite
     ====  ========================================================  ===============

     How 4-beat walks are told from gallops: by the footfall *sequence*, with the
     pair symmetry as a check, never by duty factor (running walks have duty < 0.5,
     slow gallops may exceed it). A 4-beat cycle either alternates fore, hind, fore,
     hind (the only sequences possible when each pair is half a stride apart: the
     walks) or lands both fores in succession and both hinds in succession (the pair
     lags are then short: the gallops). Alternating sequences that are not symmetric,
     and consecutive ones whose pairs are both symmetric, are left ``irregular``.

The neural gait and contact quality (when the CPG's swing phases are given)
----------------------------------------------------------------------------
``analyze(..., swing=Recording.swing)`` reads the footfalls against the CPG's rhythm
(docs/gait_analysis.md gives the data behind each rule and threshold):

a. The CPG's stance phases (``~swing``) are debounced like the contacts (the persistence
   filter of step 1, not its ``MIN_STANCE_S`` drop): its swing flag flickers for 2-10 ms
   at times.
b. Scuff: a debounced contact lying wholly inside one CPG swing; it becomes swing.
   Stutter: a gap lying strictly inside one CPG stance (the foot lifts and lands again
   while its CPG stays in stance); it is filled, so the stance is one footfall. Runs cut
   by the recording's ends are neither. Then ``MIN_STANCE_S`` applies as in step 1.
   ``scuff_rate`` = scuffs per whole CPG swing, ``stutter_rate`` = stutters per whole
   CPG stance (all four legs; marks in CPG phases cut by the recording's ends count in
   neither).
c. ``cpg_gait``: steps 2-5 applied to the CPG's stance phases (stance onset = the CPG's
   touchdown), with the same thresholds; ``cpg_phase``, ``cpg_phase_spread``,
   ``cpg_duty``, ``cpg_stride_period`` as for the footfalls.
d. Locked footfalls: where the CPG's own pattern is named (not irregular, standing or
   fell), the footfall gait is named from its mean phases up to a phase spread of
   ``LOCKED_SPREAD_MAX`` (instead of ``PHASE_SPREAD_MAX``): the scatter is then in how
   long each foot takes to land after its CPG's stance begins, around a neural pattern
   that holds. Missed or extra footfalls and too few strides still make it irregular.
e. ``gait_quality``: ``clean``, or the raised flags joined by ``+``: ``scuffing``
   (``scuff_rate >= QUALITY_RATE``), ``stuttering`` (``stutter_rate >= QUALITY_RATE``),
   ``jittering`` (named by rule d only); "" for fell sets or without the CPG's phases.
   ``gaits_agree``: ``gait == cpg_gait`` (the same name, ``irregular`` and ``fell``
   included). So ``irregular`` with a named ``cpg_gait``
   means a clean neural rhythm the feet do not follow; ``irregular`` in both, no rhythm.

``flight``: the fraction of the LF strides' span (the whole recording without strides)
with no foot on the ground (the footfalls of step 1, or b). Slip is not measured: the
recording holds no foot positions.

Trunk metrics (NaN when no trunk is given)
------------------------------------------
- ``speed``: distance along the trunk's heading over the whole recording / its duration
  (m/s; :func:`heading_distance`; world +x displacement when no orientation is given); ``froude`` = speed**2 / (GRAVITY * leg_length).
- ``pitch`` = elevation of the body x axis above the horizontal (asin of its world z
  component): positive = nose up. ``roll`` = elevation of the body y (left) axis:
  positive = left side up. Both are yaw independent; ``*_mean`` average them over the
  recording (rad).
- ``tilt_dpitch`` [B, 2]: for pair 0 = LF+RH and pair 1 = LH+RF, the change of pitch
  over that diagonal pair's support phase (a run of samples with both feet of the pair
  in contact: pitch at its last sample minus pitch at its first), averaged over the
  complete runs in the recording (rad). ``tilt`` names it for trotting sets: "up" when
  above +TILT_THRESHOLD_RAD, "down" when below -TILT_THRESHOLD_RAD, else "level";
  "" for sets that are not trotting.
- ``load_mean`` [B, 4] (only with ``loads``): mean normal force of each leg while it is
  in contact (N).

Speed: the signals are handled as runs (start, length, value), not sample by sample,
after one pass over the samples. On the 2-core development machine (NumPy 2.4),
10,000 sets of 3 s at 2 ms (contacts [10000, 1500, 4], tiled from the demo sweep) took
0.95 s before the CPG was read (quadgait 0.2), 0.54 s now from the contacts alone and
1.03 s with the CPG's phases (1.08x the 0.2 time); with trunk and loads as well, 4.0 s
then and 3.9 s now with the CPG. ``python tests/test_gait.py`` times the synthetic
case. Sets are processed in blocks of ``BLOCK_SAMPLES``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from quadgait import _choices
from quadgait.engines.common import (
    heading_distance,  # trunk geometry, shared with Rollout.distance
)

LEGS = _choices.LEGS
GAIT_NAMES = (
    "walk_lateral", "walk_diagonal", "trot", "pace", "bound", "half_bound", "pronk",
    "canter_left", "canter_right", "gallop_transverse_left", "gallop_transverse_right",
    "gallop_rotary_left", "gallop_rotary_right", "standing", "irregular", "fell",
)
TILT_NAMES = ("level", "up", "down")

# --- thresholds -----------------------------------------------------------------
# Contact/gap runs shorter than this are chatter: MuJoCo touchdown bounces last a few
# ms, while the shortest stances seen in this model are ~36 ms (docs/model.md, "How the body
# was found"). Applied to the CPG's phases too, whose flicker (313 runs of 2-10 ms) it separates from their real phases
# (41 runs of 12-60 ms, 127,291 longer); +/-50 % changes no name (docs/gait_analysis.md).
DEBOUNCE_S = 0.012
# Contacts shorter than this (after debouncing) are toe scuffs in mid-swing, not
# footfalls: scuffs last < 30 ms in this model, real stances >= 60 ms even at a 0.2 s
# stride with duty 0.3. On a 77-set k2 x theta_d.st sweep, counting scuffs left 43 sets
# irregular (extra footfalls); dropping contacts < 30 ms left 22. With the CPG's phases,
# stutters are joined first; +/-50 % then changes at most 1 name (docs/gait_analysis.md).
MIN_STANCE_S = 0.030
# Two legs land "together" when their phases differ by less than this (docs/model.md, "Gait names";
# its data: docs/gait_analysis.md).
TOGETHER = 0.10
# A pair is "half a stride apart" (symmetric) when its lag is 0.5 +/- this; leaves room
# for the jitter of emergent gaits while staying clear of gallop lags (<~0.3).
SYMMETRY_TOL = 0.15
# Above this phase spread (1 - R; 0.10 ~ a circular s.d. of 0.07 stride, 2/3 of
# TOGETHER) stride-to-stride scatter is too large for the groups to be a stable pattern.
PHASE_SPREAD_MAX = 0.10
# Fewest regular strides for a name: a circular mean and spread of fewer mean little.
MIN_STRIDES = 3
# Most of the complete strides that may have a missed/extra footfall (one stumble in a
# few strides is tolerated, a leg stepping at another frequency is not).
MAX_ODD_FRACTION = 0.25
# Footfalls locked to a stable CPG rhythm (the CPG's own pattern named: rule d of the module docstring) are
# named from their mean phases up to this phase spread, and flagged jittering above
# PHASE_SPREAD_MAX: the scatter is then in when each foot lands after its CPG stance
# begins, around a neural pattern that holds. The largest spread of the 1,087 CPG-locked
# sets of the demo and speed x k2 maps was 0.335 (docs/gait_analysis.md); no gap separates
# them from the 19 sets without a CPG rhythm (0.05-0.56).
LOCKED_SPREAD_MAX = 0.35
# A set is flagged scuffing (stuttering) when its feet touch down inside a CPG swing (lift
# inside a CPG stance) at least this often per swing (per stance): one in ten. Stutter rates
# are 0 in 72 % of the maps' sets and spread flat from 0.02 to 0.6 over the rest.
QUALITY_RATE = 0.10
# Pitch change over a diagonal support (rad) above which the trunk counts as tilting up
# or down: 0.29 degree, ~2 mm of height between fore and hind hips 0.37 m apart. The
# trot of the bundled body tilts by -0.7 to +0.7 degree over a support depending on
# speed (experiments/reproduce.py, docs/reproduce_d_tilt.png); 0.02 rad (1.1 degree)
# called every such support level.
TILT_THRESHOLD_RAD = 0.005
# Gravity for the Froude number (m/s^2).
GRAVITY = 9.81
# Default leg length for the Froude number (m): the stance leg of the bundled body (docs/model.md, "The body").
LEG_LENGTH = 0.22
# Sets are analysed in blocks of about this many contact samples (B*T*4) to bound memory.
BLOCK_SAMPLES = 1 << 23

_DIAG = ((0, 3), (1, 2))


@dataclasses.dataclass(frozen=True)
class Thresholds:
    """The thresholds of the analysis (defaults: the module constants, explained there).

    Static configuration: pass ``analyze(..., thresholds=Thresholds(together=0.08))``, or
    a field by name, ``analyze(..., debounce_s=0.0)``.
    """

    debounce_s: float = DEBOUNCE_S
    min_stance_s: float = MIN_STANCE_S
    together: float = TOGETHER
    symmetry_tol: float = SYMMETRY_TOL
    phase_spread_max: float = PHASE_SPREAD_MAX
    locked_spread_max: float = LOCKED_SPREAD_MAX
    min_strides: int = MIN_STRIDES
    max_odd_fraction: float = MAX_ODD_FRACTION
    quality_rate: float = QUALITY_RATE


THRESHOLDS = Thresholds()

# Which gait a table's reader (a plot, an objective) takes: the footfalls' or the CPG's.
GAIT_SOURCES = _choices.GAIT_SOURCES


def source_columns(source: str) -> dict[str, str]:
    """The result-table columns (:func:`quadgait.analysis.summary.to_frame`) holding a gait source's
    fields, by the footfall column's name: ``gait``, ``phase_spread``, ``phase_<leg>`` and
    ``duty_<leg>`` (``"cpg"``: ``cpg_gait``, ``cpg_phase_spread``, ...)."""
    if source not in GAIT_SOURCES:
        raise ValueError(f"gait source must be one of {', '.join(GAIT_SOURCES)}, got {source!r}")
    names = ["gait", "phase_spread"] + [f"phase_{leg}" for leg in LEGS[1:]] + [f"duty_{leg}" for leg in LEGS]
    prefix = "" if source == "footfall" else "cpg_"
    return {n: prefix + n for n in names}


# --- small helpers ----------------------------------------------------------------
def circ_dist(a, b):
    """Circular distance between phases (fractions of a cycle), in [0, 0.5]."""
    return np.abs(np.mod(np.asarray(a) - np.asarray(b) + 0.5, 1.0) - 0.5)


def _wrap01(x):
    """x mod 1 in [0, 1) (np.mod can round tiny negatives up to exactly 1.0)."""
    y = np.mod(x, 1.0)
    return np.where(y >= 1.0, 0.0, y)


def _circ_stats(groups, phases, n_groups, weights=None):
    """Per-group circular mean (in [0,1)), mean resultant length R and sample count."""
    w = np.ones_like(phases) if weights is None else weights.astype(float)
    ang = 2.0 * np.pi * phases
    n = np.bincount(groups, weights=w, minlength=n_groups)
    c = np.bincount(groups, weights=w * np.cos(ang), minlength=n_groups)
    s = np.bincount(groups, weights=w * np.sin(ang), minlength=n_groups)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, _wrap01(np.arctan2(s, c) / (2 * np.pi)), np.nan)
        r = np.where(n > 0, np.hypot(c, s) / n, np.nan)
    return mean, r, n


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

# --- naming -----------------------------------------------------------------------
def classify(phase, thresholds: Thresholds = THRESHOLDS):
    """Name mean touchdown phases [..., 4] (LF = 0) by the table in the module docstring.

    Returns a str array of shape phase.shape[:-1]; NaN phases give "irregular".
    """
    ph = np.asarray(phase, dtype=float)
    shape = ph.shape[:-1]
    ph = ph.reshape(-1, 4)
    bad = ~np.all(np.isfinite(ph), axis=1)
    ph = np.where(bad[:, None], 0.0, ph)
    d = circ_dist(ph[:, :, None], ph[:, None, :])  # [N, 4, 4]
    reach = (d < thresholds.together).astype(np.int64)
    for _ in range(2):  # transitive closure: 4 nodes need paths of length <= 3
        reach = np.minimum(reach @ reach, 1)
    together = reach.astype(bool)
    n_beats = np.rint((1.0 / together.sum(-1)).sum(-1)).astype(int)

    def tog(i, j):
        return together[:, i, j]

    tol = thresholds.symmetry_tol
    sym = (d[:, 0, 2] >= 0.5 - tol) & (d[:, 1, 3] >= 0.5 - tol)
    fore_left = _wrap01(ph[:, 2] - ph[:, 0]) > 0.5  # LF lands second of the fores
    hind_left = _wrap01(ph[:, 3] - ph[:, 1]) > 0.5  # LH lands second of the hinds
    rank = np.argsort(np.argsort(ph, axis=1, kind="stable"), axis=1)
    fores_apart_in_sequence = np.abs(rank[:, 0] - rank[:, 2]) == 2  # F H F H
    lateral = rank[:, 3] == 1  # RH is the next foot down after LF

    side = np.where(fore_left, "left", "right")
    kind = np.where(fore_left == hind_left, "transverse", "rotary")
    gallop = np.char.add(np.char.add(np.char.add("gallop_", kind), "_"), side)
    canter = np.char.add("canter_", side)
    walk = np.where(lateral, "walk_lateral", "walk_diagonal")
    conds = [
        bad,
        n_beats == 1,
        (n_beats == 2) & tog(0, 3) & tog(1, 2) & sym,
        (n_beats == 2) & tog(0, 1) & tog(2, 3) & sym,
        (n_beats == 2) & tog(0, 2) & tog(1, 3),
        (n_beats == 3) & (tog(0, 3) | tog(1, 2)),
        (n_beats == 3) & tog(1, 3),
        (n_beats == 4) & fores_apart_in_sequence & sym,
        (n_beats == 4) & ~fores_apart_in_sequence & ~sym,
    ]
    choices = ["irregular", "pronk", "trot", "pace", "bound", canter, "half_bound",
               walk, gallop]
    out = np.select(conds, [np.broadcast_to(np.asarray(x, dtype="<U24"), bad.shape)
                            for x in choices], default="irregular")
    return out.reshape(shape)


# --- targets: regions of the phase space that objectives aim at ------------------------
class PhaseBand(NamedTuple):
    """The touchdown phase of leg ``leg`` minus that of leg ``ref`` (circular, fractions of
    a stride; legs 0 LF, 1 LH, 2 RF, 3 RH) lies in [low, high] (high may pass 1)."""

    leg: int
    ref: int
    low: float
    high: float


_MIRROR = (2, 3, 0, 1)  # LF <-> RF, LH <-> RH


@dataclasses.dataclass(frozen=True)
class GaitTarget:
    """A gait as a region of the phase space, for objectives (:func:`target_distance`).

    ``bands``: the fore lag (RF - LF), the hind lag (RH - LH) and the fore-hind offsets
    (a hind foot's phase relative to a fore foot's) that the naming rules of
    :func:`classify` allow for this name, as circular intervals drawn from the same
    thresholds (TOGETHER, SYMMETRY_TOL). For the canters and gallops they form a chain of
    gaps from each foot to the next around the stride, which fixes the footfall sequence.
    A pattern inside every band by a little margin is named ``name`` by :func:`classify`
    (a property test checks this); the canonical patterns lie inside. ``duty``: the duty
    factors expected of the gait (a soft term of the objective).
    """

    name: str
    bands: tuple[PhaseBand, ...]
    duty: tuple[float, float]

    def mirrored(self, name: str) -> GaitTarget:
        """The left-right mirror image (the other lead)."""
        return GaitTarget(name, tuple(PhaseBand(_MIRROR[b.leg], _MIRROR[b.ref], b.low, b.high)
                                      for b in self.bands), self.duty)


def _targets() -> dict[str, GaitTarget]:
    T, S = TOGETHER, SYMMETRY_TOL
    LF, LH, RF, RH = range(4)
    half = (0.5 - S, 0.5 + S)  # a symmetric pair: half a stride apart
    together = (-T, T)
    apart = (T, 1.0 - T)
    lead_gap = (T, 0.5 - S - 0.01)  # an asymmetric pair: the second foot soon after the first
    sym = (PhaseBand(RF, LF, *half), PhaseBand(RH, LH, *half))
    walk_duty, run_duty = (0.5, 1.0), (0.1, 0.6)
    t = [
        GaitTarget("trot", sym + (PhaseBand(LH, RF, *together), PhaseBand(RH, LF, *together)), (0.25, 0.65)),
        GaitTarget("pace", sym + (PhaseBand(LH, LF, *together), PhaseBand(RH, RF, *together)), (0.25, 0.65)),
        # Walks: each hind foot lands between the two fores (lateral: LF, RH, RF, LH).
        GaitTarget("walk_lateral", sym + (PhaseBand(LH, LF, 0.5 + T, 1.0 - T), PhaseBand(RH, RF, 0.5 + T, 1.0 - T),
                                          PhaseBand(RH, LF, T, 0.5 - T), PhaseBand(LH, RF, T, 0.5 - T)), walk_duty),
        GaitTarget("walk_diagonal", sym + (PhaseBand(LH, LF, T, 0.5 - T), PhaseBand(RH, RF, T, 0.5 - T),
                                           PhaseBand(RH, LF, 0.5 + T, 1.0 - T), PhaseBand(LH, RF, 0.5 + T, 1.0 - T)),
                   walk_duty),
        GaitTarget("bound", (PhaseBand(RF, LF, *together), PhaseBand(RH, LH, *together))
                   + tuple(PhaseBand(h, f, *apart) for h in (LH, RH) for f in (LF, RF)), run_duty),
        GaitTarget("half_bound", (PhaseBand(RH, LH, *together), PhaseBand(RF, LF, *apart))
                   + tuple(PhaseBand(h, f, *apart) for h in (LH, RH) for f in (LF, RF)), run_duty),
        GaitTarget("pronk", (PhaseBand(RF, LF, *together), PhaseBand(RH, LH, *together), PhaseBand(LH, LF, *together)),
                   run_duty),
        # Canter, left lead: RH, then the diagonal LH + RF together, then LF alone.
        GaitTarget("canter_left", (PhaseBand(RF, LF, 0.5, 1.0 - T), PhaseBand(LH, RF, *together),
                                   PhaseBand(RF, RH, T, 0.5), PhaseBand(RH, LF, *apart), PhaseBand(LH, LF, *apart),
                                   PhaseBand(LH, RH, *apart)), (0.2, 0.6)),
        # Gallops as a chain of gaps around the cycle (each foot to the next). In-band gaps then
        # sum to exactly one stride, so the chain fixes the sequence, not only the lags.
        # Transverse, left leads: LF, RH, LH, RF (hinds, then fores, the left foot second).
        GaitTarget("gallop_transverse_left", (PhaseBand(RH, LF, T, 0.8), PhaseBand(LH, RH, *lead_gap),
                                              PhaseBand(RF, LH, T, 0.5), PhaseBand(LF, RF, *lead_gap)), (0.1, 0.5)),
        # Rotary, fore lead left, hind lead right: LF, LH, RH, RF.
        GaitTarget("gallop_rotary_left", (PhaseBand(LH, LF, T, 0.8), PhaseBand(RH, LH, *lead_gap),
                                          PhaseBand(RF, RH, T, 0.5), PhaseBand(LF, RF, *lead_gap)), (0.1, 0.5)),
    ]
    out = {x.name: x for x in t}
    for name in ("canter_left", "gallop_transverse_left", "gallop_rotary_left"):
        other = name.replace("left", "right")
        out[other] = out[name].mirrored(other)
    return out


TARGETS: dict[str, GaitTarget] = _targets()
# Families an objective can aim at as a whole: the leads of one gait, or both walks.
FAMILIES: dict[str, tuple[str, ...]] = {
    "walk": ("walk_lateral", "walk_diagonal"),
    "canter": ("canter_left", "canter_right"),
    "gallop_transverse": ("gallop_transverse_left", "gallop_transverse_right"),
    "gallop_rotary": ("gallop_rotary_left", "gallop_rotary_right"),
    "gallop": ("gallop_transverse_left", "gallop_transverse_right", "gallop_rotary_left", "gallop_rotary_right"),
}
# The distance given to sets with no phases (no regular stride): the largest a region can be off.
NO_PHASE_DISTANCE = 2.0


def target_names(name: str) -> tuple[str, ...]:
    """The targets a gait or family name stands for (``canter`` -> both leads)."""
    if name in FAMILIES:
        return FAMILIES[name]
    if name in TARGETS:
        return (name,)
    raise ValueError(f"unknown target gait {name!r}; known: {', '.join([*TARGETS, *FAMILIES])}")


def target_distance(phase, target: str, margin: float = 0.0):
    """How far mean touchdown phases [..., 4] (LF = 0) lie outside a target region.

    The sum over the target's bands of the circular distance (fractions of a stride) from
    the phase difference to the band, each band narrowed by ``margin`` on both sides; 0
    inside. For a family (``canter``) the least over its members. NaN phases give
    :data:`NO_PHASE_DISTANCE`.
    """
    ph = np.asarray(phase, dtype=float)
    best = None
    for name in target_names(target):
        d = np.zeros(ph.shape[:-1])
        for b in TARGETS[name].bands:
            centre, width = (b.low + b.high) / 2.0, (b.high - b.low) / 2.0 - margin
            d = d + np.maximum(circ_dist(ph[..., b.leg] - ph[..., b.ref], centre) - width, 0.0)
        best = d if best is None else np.minimum(best, d)
    return np.where(np.all(np.isfinite(ph), axis=-1), best, NO_PHASE_DISTANCE)


def duty_distance(duty, target: str):
    """Mean over legs of how far duty factors [..., 4] lie outside the target's duty range
    (for a family: of the member nearest in phase is not known here, so the widest range)."""
    names = target_names(target)
    lo = min(TARGETS[n].duty[0] for n in names)
    hi = max(TARGETS[n].duty[1] for n in names)
    d = np.asarray(duty, dtype=float)
    out = np.mean(np.maximum(lo - d, 0.0) + np.maximum(d - hi, 0.0), axis=-1)
    return np.where(np.all(np.isfinite(d), axis=-1), out, 1.0)


# --- result -----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class GaitAnalysis:
    """Gait metrics of a batch of B sets (B = 1 when the input was [T, 4]).

    All fields are read-only NumPy arrays with a leading batch axis; trunk and load
    fields are NaN when that input was not given. See the module docstring for the
    definitions.
    """

    gait: np.ndarray          # [B] str, one of GAIT_NAMES
    duty: np.ndarray          # [B, 4] stance fraction
    phase: np.ndarray         # [B, 4] mean touchdown phase, LF = 0, in [0, 1)
    phase_spread: np.ndarray  # [B] mean over LH, RF, RH of 1 - R (NaN: no regular stride)
    stride_period: np.ndarray  # [B] s, mean LF touchdown interval
    n_strides: np.ndarray     # [B] int, regular strides
    n_odd: np.ndarray         # [B] int, complete strides with a missed/extra footfall
    speed: np.ndarray         # [B] m/s
    froude: np.ndarray        # [B]
    pitch_mean: np.ndarray    # [B] rad, nose up > 0
    roll_mean: np.ndarray     # [B] rad, left side up > 0
    tilt: np.ndarray          # [B, 2] str: "level"/"up"/"down" when trotting, else ""
    tilt_dpitch: np.ndarray   # [B, 2] rad, pitch change over each diagonal support
    load_mean: np.ndarray     # [B, 4] N, mean load while in contact
    fell: np.ndarray          # [B] bool, as given
    flight: np.ndarray        # [B] fraction of the strides' span with no foot down
    # The neural gait and the contact quality (given the CPG's swing phases; else "" / NaN):
    cpg_gait: np.ndarray      # [B] str, the same naming applied to the CPG's stance phases
    cpg_phase: np.ndarray     # [B, 4] mean CPG stance-onset phase, LF = 0
    cpg_phase_spread: np.ndarray  # [B]
    cpg_stride_period: np.ndarray  # [B] s
    cpg_duty: np.ndarray      # [B, 4] CPG stance fraction
    gaits_agree: np.ndarray   # [B] bool, gait == cpg_gait (False without the CPG's phases)
    gait_quality: np.ndarray  # [B] str: clean, or scuffing / stuttering / jittering joined by +
    scuff_rate: np.ndarray    # [B] contacts inside a whole CPG swing, per whole CPG swing
    stutter_rate: np.ndarray  # [B] lifts inside a whole CPG stance, per whole CPG stance

    def __len__(self):
        return int(self.gait.shape[0])

    def row(self, i) -> dict:
        """Plain, JSON-serialisable dict of set i (NaN -> None)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)[i]
            out[f.name] = _plain(v.tolist() if isinstance(v, np.ndarray) else v.item())
        return out

    __getitem__ = row

    def records(self) -> list:
        """List of :meth:`row` dicts, one per set."""
        return [self.row(i) for i in range(len(self))]


def _plain(v):
    if isinstance(v, list):
        return [_plain(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


# --- analysis ---------------------------------------------------------------------
def _pitch_roll(quat):
    """Pitch (body x axis elevation, nose up > 0), roll (body y elevation, left up > 0)."""
    w, x, y, z = (quat[..., i].astype(np.float64) for i in range(4))
    n2 = w * w + x * x + y * y + z * z
    with np.errstate(invalid="ignore", divide="ignore"):
        pitch = np.arcsin(np.clip(2.0 * (x * z - w * y) / n2, -1.0, 1.0))
        roll = np.arcsin(np.clip(2.0 * (y * z + w * x) / n2, -1.0, 1.0))
    return pitch, roll


def _support_dpitch(support, pitch):
    """Mean pitch change over complete True runs of support [B, T] (NaN if none)."""
    B, T = support.shape
    starts = np.zeros_like(support)
    starts[:, 1:] = support[:, 1:] & ~support[:, :-1]
    ends = np.zeros_like(support)
    ends[:, :-1] = support[:, :-1] & ~support[:, 1:]
    bs, ts = np.nonzero(starts)
    be, te = np.nonzero(ends)
    gs, ge = bs * (T + 1) + ts, be * (T + 1) + te
    i = np.searchsorted(ge, gs, side="left")  # first run end at or after each start
    ok = i < ge.size
    i = np.clip(i, 0, max(ge.size - 1, 0))
    if ge.size:
        ok &= be[i] == bs
    delta = pitch[be[i[ok]], te[i[ok]]] - pitch[bs[ok], ts[ok]] if ok.any() else np.zeros(0)
    tot = np.bincount(bs[ok], weights=delta, minlength=B)
    n = np.bincount(bs[ok], minlength=B)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, tot / np.maximum(n, 1), np.nan)


def _rhythm(r: _Runs, B, T, dt):
    """Stride metrics of footfall runs (rows leg * B + set): the phases, their spread,
    regular and odd stride counts, the mean period, duty over the strides' span, and
    whether any leg lifts off; plus the span [lo, hi) of the LF strides in samples."""
    tab = _stride_table(_touchdown_lists(r, B), B, T)
    sb, reg = tab["b"], tab["regular"]
    odd = tab["complete"] & ~reg

    n_strides = np.bincount(sb, weights=reg, minlength=B).astype(np.int64)
    n_odd = np.bincount(sb, weights=odd, minlength=B).astype(np.int64)
    n_lf = np.bincount(sb, minlength=B)
    with np.errstate(invalid="ignore", divide="ignore"):
        period = np.bincount(sb, weights=tab["P"], minlength=B) / n_lf * dt
    phase = np.full((B, 4), np.nan)
    phase[n_strides > 0, 0] = 0.0
    spread = np.zeros(B)
    for j in (1, 2, 3):
        pj = np.where(reg, tab["phase"][:, j], 0.0)
        mean, rr, _ = _circ_stats(sb, pj, B, weights=reg)
        phase[:, j] = mean
        spread += (1.0 - rr) / 3.0

    # Duty over the span of LF strides (the whole recording without strides).
    lo = np.zeros(B, dtype=np.int64)
    hi = np.full(B, T, dtype=np.int64)
    if sb.size:
        first = np.searchsorted(sb, np.arange(B), side="left")
        last = np.searchsorted(sb, np.arange(B), side="right") - 1
        has = n_lf > 0
        lo[has] = tab["s"][first[has]].astype(np.int64)
        hi[has] = (tab["s"][last[has]] + tab["P"][last[has]]).astype(np.int64)
    on = r.value
    b_on = r.row[on] % max(B, 1)
    overlap = np.clip(np.minimum(r.pos[on] + r.length[on], hi[b_on]) - np.maximum(r.pos[on], lo[b_on]), 0, None)
    with np.errstate(invalid="ignore", divide="ignore"):
        duty = (np.bincount(r.row[on], weights=overlap, minlength=4 * B).reshape(4, B)
                / np.maximum(hi - lo, 1)).T  # [B, 4]
    if T == 0:
        duty[:] = np.nan
    liftoff = on & (r.pos + r.length < T)  # merged runs: a contact run ending inside is a liftoff
    stepping = np.bincount(r.row[liftoff] % max(B, 1), minlength=B)[:B] > 0
    return dict(duty=duty, phase=phase, phase_spread=np.where(n_strides > 0, spread, np.nan),
                stride_period=period, n_strides=n_strides, n_odd=n_odd, stepping=stepping,
                lo=lo, hi=hi)


def _analyze_block(c, dt, trunk_pos, trunk_quat, loads, debounce_s, min_stance_s, swing):
    """Metrics (no names) of a block of sets; c (and swing) is [B, T, 4] bool."""
    B, T, _ = c.shape
    cpg = None if swing is None else _cpg_runs(~_legs_first(swing), dt, debounce_s)
    runs, quality = _footfall_runs(_legs_first(c), dt, debounce_s, min_stance_s, cpg)
    m = _rhythm(runs, B, T, dt)
    cl = runs.decode().reshape(4, B, T)

    t = np.arange(T)
    window = (t >= m["lo"][:, None]) & (t < m["hi"][:, None])
    with np.errstate(invalid="ignore", divide="ignore"):
        m["flight"] = (window & ~cl.any(axis=0)).sum(-1) / np.maximum(m["hi"] - m["lo"], 1)
    if T == 0:
        m["flight"] = np.full(B, np.nan)

    nan = np.full(B, np.nan)
    speed, pitch_mean, roll_mean = nan.copy(), nan.copy(), nan.copy()
    tilt_dpitch = np.full((B, 2), np.nan)
    if trunk_pos is not None and T > 1:
        if trunk_quat is not None:  # along the heading (heading_distance)
            speed = heading_distance(trunk_pos, trunk_quat) / ((T - 1) * dt)
        else:
            x = np.asarray(trunk_pos)[..., 0]
            speed = (x[:, -1].astype(float) - x[:, 0]) / ((T - 1) * dt)
    if trunk_quat is not None and T > 0:
        pitch, roll = _pitch_roll(np.asarray(trunk_quat))
        pitch_mean, roll_mean = pitch.mean(-1), roll.mean(-1)
        for p, (a, b) in enumerate(_DIAG):
            tilt_dpitch[:, p] = _support_dpitch(cl[a] & cl[b], pitch)
    load_mean = np.full((B, 4), np.nan)
    if loads is not None:
        ld = np.moveaxis(np.asarray(loads, dtype=float), -1, 0)  # [4, B, T]
        with np.errstate(invalid="ignore", divide="ignore"):
            load_mean = ((ld * cl).sum(-1) / cl.sum(-1)).T
    m.update(speed=speed, pitch_mean=pitch_mean, roll_mean=roll_mean,
             tilt_dpitch=tilt_dpitch, load_mean=load_mean)
    if cpg is not None:
        neural = _rhythm(cpg, B, T, dt)  # the neural gait
        m.update({f"cpg_{k}": v for k, v in neural.items()})
        per_set = lambda x: x.reshape(4, B).sum(0)  # noqa: E731
        with np.errstate(invalid="ignore", divide="ignore"):
            m["scuff_rate"] = per_set(quality.scuffs) / per_set(quality.whole_swings)
            m["stutter_rate"] = per_set(quality.stutters) / per_set(quality.whole_stances)
    return m


def _names(m, th: Thresholds, fell, spread_max):
    """Names from a block's metrics (module docstring, step 5); spread_max scalar or [B]."""
    with np.errstate(invalid="ignore"):
        unstable = ((m["n_strides"] < th.min_strides) | ~(m["phase_spread"] <= spread_max)
                    | (m["n_odd"] > th.max_odd_fraction * (m["n_strides"] + m["n_odd"])))
    gait = np.where(unstable, "irregular", classify(m["phase"], th))
    gait = np.where(~m["stepping"], "standing", gait)
    return np.where(fell, "fell", gait).astype("<U24")


_UNNAMED = ("irregular", "standing", "fell")
QUALITY_FLAGS = ("scuffing", "stuttering", "jittering")


def _quality(flags, fell):
    """``clean``, or the raised flags joined by ``+`` (order of QUALITY_FLAGS); "" if fell."""
    out = np.full(fell.shape, "", dtype="<U40")
    for name, raised in zip(QUALITY_FLAGS, flags):
        out = np.where(raised, np.char.add(np.char.add(out, np.where(out == "", "", "+")), name), out)
    return np.where(fell, "", np.where(out == "", "clean", out)).astype("<U40")


def analyze(contacts, dt, *, trunk_pos=None, trunk_quat=None, loads=None, swing=None,
            leg_length=LEG_LENGTH, fell=None, thresholds: Thresholds | None = None,
            **overrides) -> GaitAnalysis:
    """Analyse the footfalls of one set ([T, 4]) or a batch ([B, T, 4]).

    contacts: bool (True = foot on ground), legs LF, LH, RF, RH, sampled every dt s.
    trunk_pos [.., T, 3] (x forward, z up), trunk_quat [.., T, 4] (w, x, y, z; body x
    forward, y left), loads [.., T, 4] (N): optional. swing [.., T, 4] bool: the CPG's
    swing phases (``Recording.swing``), optional: given, the footfalls are read against
    them (module docstring, "The neural gait and contact quality") and the neural gait
    (``cpg_*``) and contact quality are reported. fell: bool [B] or scalar; flagged sets
    are named "fell". ``thresholds`` (:class:`Thresholds`), or any of its fields by name.
    The result always has a leading batch axis (B = 1 for [T, 4]).
    """
    thresholds = THRESHOLDS if thresholds is None else thresholds
    if overrides:
        unknown = sorted(set(overrides) - {f.name for f in dataclasses.fields(Thresholds)})
        if unknown:
            raise TypeError(f"analyze() got an unknown threshold {unknown[0]!r}")
        thresholds = dataclasses.replace(thresholds, **overrides)
    th = thresholds
    if not dt > 0:
        raise ValueError("dt must be positive")
    c = _as_batch(contacts)
    B, T, _ = c.shape

    def batch(a, last, what):
        if a is None:
            return None
        a = np.asarray(a)
        a = a[None] if a.ndim == 2 else a
        if a.shape != (B, T, last):
            raise ValueError(f"{what}: expected shape [{B}, {T}, {last}] (or unbatched), got {a.shape}")
        return a

    pos, quat = batch(trunk_pos, 3, "trunk_pos"), batch(trunk_quat, 4, "trunk_quat")
    ld, sw = batch(loads, 4, "loads"), batch(swing, 4, "swing")
    sw = None if sw is None else sw.astype(bool, copy=False)
    fell_arr = np.zeros(B, bool) if fell is None else np.broadcast_to(
        np.asarray(fell, dtype=bool), (B,)).copy()

    step = max(1, BLOCK_SAMPLES // max(4 * T, 1))
    parts = []
    for i in range(0, max(B, 1), step):
        sl = slice(i, i + step)
        pick = lambda a: None if a is None else a[sl]  # noqa: E731
        parts.append(_analyze_block(c[sl], dt, pick(pos), pick(quat), pick(ld),
                                    th.debounce_s, th.min_stance_s, pick(sw)))
    m = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    if sw is not None:
        neural = {k[4:]: v for k, v in m.items() if k.startswith("cpg_")}
        cpg_gait = _names(neural, th, fell_arr, th.phase_spread_max)
        locked = ~np.isin(cpg_gait, _UNNAMED)
        gait = _names(m, th, fell_arr, np.where(locked, th.locked_spread_max, th.phase_spread_max))
        with np.errstate(invalid="ignore"):
            flags = (m["scuff_rate"] >= th.quality_rate, m["stutter_rate"] >= th.quality_rate,
                     locked & ~np.isin(gait, _UNNAMED) & (m["phase_spread"] > th.phase_spread_max))
        cpg = dict(cpg_gait=cpg_gait, cpg_phase=m["cpg_phase"],
                   cpg_phase_spread=m["cpg_phase_spread"],
                   cpg_stride_period=m["cpg_stride_period"], cpg_duty=m["cpg_duty"],
                   gaits_agree=cpg_gait == gait, gait_quality=_quality(flags, fell_arr),
                   scuff_rate=m["scuff_rate"], stutter_rate=m["stutter_rate"])
    else:
        gait = _names(m, th, fell_arr, th.phase_spread_max)
        nan, nan4 = np.full(B, np.nan), np.full((B, 4), np.nan)
        cpg = dict(cpg_gait=np.full(B, "", "<U24"), cpg_phase=nan4, cpg_phase_spread=nan,
                   cpg_stride_period=nan.copy(), cpg_duty=nan4.copy(),
                   gaits_agree=np.zeros(B, bool), gait_quality=np.full(B, "", "<U40"),
                   scuff_rate=nan.copy(), stutter_rate=nan.copy())

    dp = m["tilt_dpitch"]
    tilt = np.where(dp > TILT_THRESHOLD_RAD, "up",
                    np.where(dp < -TILT_THRESHOLD_RAD, "down", "level"))
    tilt = np.where((gait == "trot")[:, None] & np.isfinite(dp), tilt, "").astype("<U8")
    froude = m["speed"] ** 2 / (GRAVITY * leg_length)

    fields = dict(gait=gait, duty=m["duty"], phase=m["phase"],
                  phase_spread=m["phase_spread"], stride_period=m["stride_period"],
                  n_strides=m["n_strides"], n_odd=m["n_odd"], speed=m["speed"], froude=froude,
                  pitch_mean=m["pitch_mean"], roll_mean=m["roll_mean"], tilt=tilt,
                  tilt_dpitch=dp, load_mean=m["load_mean"], fell=fell_arr,
                  flight=m["flight"], **cpg)
    for v in fields.values():
        v.flags.writeable = False
    return GaitAnalysis(**fields)
