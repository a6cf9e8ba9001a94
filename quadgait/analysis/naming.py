"""Gait names from mean touchdown phases, and the thresholds of the whole analysis.

The names, the order they are tried in and the rule of each are in :mod:`quadgait.analysis.gait`'s
docstring; the data behind each threshold in docs/gait_analysis.md. :func:`classify` names
phases [..., 4] (LF = 0); :data:`THRESHOLDS` holds the defaults an analysis runs with.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from quadgait import _choices

LEGS = _choices.LEGS
GAIT_NAMES = (
    "walk_lateral", "walk_diagonal", "trot", "pace", "bound", "half_bound", "pronk",
    "canter_left", "canter_right", "gallop_transverse_left", "gallop_transverse_right",
    "gallop_rotary_left", "gallop_rotary_right", "standing", "irregular", "fell",
)
TILT_NAMES = ("level", "up", "down")

# --- thresholds -----------------------------------------------------------------
# Contact/gap runs shorter than this are chatter: touchdown bounces last a few ms, the
# shortest stances tens of ms; it also separates the CPG swing flag's flicker from its real
# phases (the data: docs/gait_analysis.md).
DEBOUNCE_S = 0.012
# Contacts shorter than this (after debouncing) are toe scuffs in mid-swing, not footfalls:
# scuffs are shorter, real stances longer even at a 0.2 s stride with duty 0.3 (the data:
# docs/gait_analysis.md).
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
# begins, around a neural pattern that holds (the data: docs/gait_analysis.md).
LOCKED_SPREAD_MAX = 0.35
# A set is flagged scuffing (stuttering) when its feet touch down inside a CPG swing (lift
# inside a CPG stance) at least this often per swing (per stance): one in ten (the data:
# docs/gait_analysis.md).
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


# Families an objective can aim at as a whole: the leads of one gait, or both walks.
FAMILIES: dict[str, tuple[str, ...]] = {
    "walk": ("walk_lateral", "walk_diagonal"),
    "canter": ("canter_left", "canter_right"),
    "gallop_transverse": ("gallop_transverse_left", "gallop_transverse_right"),
    "gallop_rotary": ("gallop_rotary_left", "gallop_rotary_right"),
    "gallop": ("gallop_transverse_left", "gallop_transverse_right", "gallop_rotary_left", "gallop_rotary_right"),
}


# The two gait changes of the paper's headline, as (the family left, the families it changes to): out of
# the walk into the trot, and out of the trot into a canter or a gallop. The ramps' hysteresis
# (experiments/hysteresis.py), the sensitivity outputs (quadgait.workflows.sensitivity.TRANSITIONS) and
# the cost-of-transport bands (experiments/cost_of_transport.py) read them here.
FAST_FAMILIES = ("canter", "gallop_transverse", "gallop_rotary")
GAIT_CHANGES: dict[str, tuple[str, tuple[str, ...]]] = {"walk-trot": ("walk", ("trot",)),
                                                         "trot-canter": ("trot", FAST_FAMILIES)}


def family(name: str) -> str:
    """A gait's family: ``walk`` for both walks, the name without its lead for canters and
    gallops (``canter_left`` -> ``canter``), else the name itself (``trot``, ``fell``). What a
    transition (:mod:`quadgait.analysis.windows`) and the headline (:mod:`quadgait.workflows.headline`)
    compare."""
    for fam in ("walk", "canter", "gallop_transverse", "gallop_rotary"):
        if name in FAMILIES[fam]:
            return fam
    return name


def without_lead(name: str) -> str:
    """A gait's name without its lead (``canter_left`` -> ``canter``); the walks stay apart: what
    the atlas's starts must agree on (:mod:`quadgait.workflows.atlas`)."""
    for side in ("_left", "_right"):
        if name.endswith(side):
            return name[: -len(side)]
    return name
