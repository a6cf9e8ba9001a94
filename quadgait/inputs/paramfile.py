"""Parameter files (TOML): the sets that ``run --params`` and ``sweep --params`` read.

Format: model parameters in a ``[params]`` table (or at the top level), names in either
spelling (readable or the paper's symbol); optional ``[body]`` table of body
parameters; an optional ``[meta]`` table, of which the run settings of :data:`META_SETTINGS`
(how to show the file's gait: its seed, engine, duration, window, ...) are applied by ``run``,
``render`` and ``sweep --params`` where the command line leaves them at their defaults
(:func:`read_settings`); the rest of ``[meta]`` (what search or the gallery noted) is kept but
not applied::

    [params]
    k2 = 0.05
    T_r = 0.045

    [body]
    trunk_mass = 1.9
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from quadgait.body import BODY_PARAMETERS
from quadgait.errors import ParameterError
from quadgait.model.params import resolve_name
from quadgait.resources import bundled_like, find

__all__ = ["read_params", "read_settings", "write_params", "read_toml", "META_SETTINGS"]

# The run settings a parameter file's [meta] may name, with their types.
META_SETTINGS: dict[str, type] = {"seed": int, "engine": str, "duration": float, "window": float, "start": str,
                                  "load_signal": str, "swing_rule": str}


def read_toml(path: str | Path, what: str, error: type[Exception] = ParameterError) -> dict[str, Any]:
    """A TOML file's contents; ``error`` with a one-line message naming ``what`` and the path if unreadable.

    A relative path that names no file is looked up among the bundled files (:mod:`quadgait.resources`).
    """
    p = find(path)
    try:
        return tomllib.loads(p.read_text())
    except OSError as e:
        like = bundled_like(path) if isinstance(e, FileNotFoundError) else []
        hint = f"; bundled: {', '.join(like)}" if like else ""
        raise error(f"cannot read {what} {str(p)!r}: {e.strerror}{hint}") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{what} {str(p)!r} is not valid TOML: {e}") from None


def read_params(path: str | Path) -> tuple[dict[str, float], dict[str, float]]:
    """(model overrides by field name, body parameters) from a TOML parameter file."""
    p = find(path)
    data = read_toml(p, "parameter file")
    table = data.get("params", {k: v for k, v in data.items() if not isinstance(v, dict)})
    body = data.get("body", {})
    if not isinstance(table, Mapping) or not isinstance(body, Mapping):
        raise ParameterError(f"parameter file {str(p)!r}: [params] and [body] must be tables")
    params: dict[str, float] = {}
    for name, value in table.items():
        field = resolve_name(name)
        params[field] = _number(p, name, value)
    body_values: dict[str, float] = {}
    for name, value in body.items():
        if name not in BODY_PARAMETERS:
            raise ParameterError(
                f"parameter file {str(p)!r}: unknown body parameter {name!r}; known: {', '.join(BODY_PARAMETERS)}"
            )
        body_values[name] = _number(p, name, value)
    return params, body_values


def read_settings(path: str | Path) -> dict[str, Any]:
    """The run settings (:data:`META_SETTINGS`) named in a parameter file's ``[meta]`` table, type-checked."""
    p = find(path)
    meta = read_toml(p, "parameter file").get("meta", {})
    if not isinstance(meta, Mapping):
        raise ParameterError(f"parameter file {str(p)!r}: [meta] must be a table")
    out: dict[str, Any] = {}
    for name, kind in META_SETTINGS.items():
        if name not in meta:
            continue
        value = meta[name]
        if kind is str:
            ok = isinstance(value, str)
        elif kind is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not ok:
            raise ParameterError(f"parameter file {str(p)!r}: [meta] {name} must be a {kind.__name__}, got {value!r}")
        out[name] = kind(value)
    return out


def _number(path: Path, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"parameter file {str(path)!r}: {name} must be a number, got {value!r}")
    return float(value)


def write_params(
    path: str | Path,
    params: Mapping[str, float],
    body: Mapping[str, float] | None = None,
    meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write a parameter file atomically (temporary name, then rename). Names as given."""
    p = Path(path)
    doc: dict[str, Any] = {}
    if meta:
        doc["meta"] = dict(meta)
    doc["params"] = {k: float(v) for k, v in params.items()}
    if body:
        doc["body"] = {k: float(v) for k, v in body.items()}
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(tomli_w.dumps(doc))
    tmp.replace(p)
    return p


