"""The quadgait modules the explorer pages read, each behind one function, and the explorer's error.

Every quadgait import of :mod:`quadgait.explorer.data`, :mod:`quadgait.explorer.commands`,
:mod:`quadgait.explorer.sim` and :mod:`quadgait.explorer.page` goes through these functions: imported when
first used (``quadgait explore --help`` loads none of them), by their layered module paths (docs/api.md,
Modules).
"""

from __future__ import annotations

# quadgait.errors is the one quadgait module imported at load time: the error class needs its base.
from quadgait.errors import QuadgaitError

__all__ = ["ExploreError", "QuadgaitError"]


class ExploreError(QuadgaitError):
    """A run directory, an option or a set the explorer cannot use (one line; exit code 2 in the CLI)."""


def _sweep():
    from quadgait.workflows import sweep

    return sweep


def _read_sweep(path):
    """A sweep directory's table (``read_sweep``, formerly ``load``), sorted by set_id."""
    sweep = _sweep()
    return (sweep.read_sweep if hasattr(sweep, "read_sweep") else sweep.load)(path)


def _atlas():
    from quadgait.workflows import atlas

    return atlas


def _ramp():
    from quadgait.workflows import ramp

    return ramp


def _heatmap():
    from quadgait.viz import heatmap

    return heatmap


def _cells():
    from quadgait.viz import cells

    return cells


def _plot():
    from quadgait.viz import plot

    return plot


def _gait():
    from quadgait.analysis import gait

    return gait


def _sim():
    from quadgait.engines import simulate as sim

    return sim


def _params():
    from quadgait.model import params

    return params


def _body():
    from quadgait import body

    return body


def _render():
    from quadgait.viz import render

    return render


def _summary():
    from quadgait.analysis import summary

    return summary



def _defaults():
    """The simulation defaults (``quadgait.config.DEFAULTS``, the one place they are stated; in a layout
    without it, a default ``SimConfig``)."""
    try:
        from quadgait.config import DEFAULTS
    except ImportError:
        return _sim().SimConfig()
    return DEFAULTS


_SETTINGS = {"start": "start", "load_signal": "load_signal", "swing_rule": "swing_rule", "engine": "engine",
             "interval": "record_interval", "dt": "dt"}


def setting(spec, key: str):
    """A run setting from its manifest's spec, the simulation default where the spec does not state it."""
    return spec[key] if key in spec else getattr(_defaults(), _SETTINGS[key])


def _short(column: str) -> str:
    """A parameter's paper symbol (``k2``), any other column as it is."""
    info = _params().PARAMETER_INFO
    return info[column].symbol if column in info else column
