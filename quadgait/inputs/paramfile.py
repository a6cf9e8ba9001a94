"""Parameter files (TOML): the sets that ``run --params`` and ``sweep --params`` read.

Format: model parameters in a ``[params]`` table (or at the top level), names in either
spelling (readable or the paper's symbol); optional ``[body]`` table of body
parameters; anything else (for example a ``[meta]`` table written by search) is kept
but not applied::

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
from quadgait.resources import find

__all__ = ["read_params", "write_params", "read_toml"]


def read_toml(path: str | Path, what: str, error: type[Exception] = ParameterError) -> dict[str, Any]:
    """A TOML file's contents; ``error`` with a one-line message naming ``what`` and the path if unreadable.

    A relative path that names no file is looked up among the bundled files (:mod:`quadgait.resources`).
    """
    p = find(path)
    try:
        return tomllib.loads(p.read_text())
    except OSError as e:
        raise error(f"cannot read {what} {str(p)!r}: {e.strerror}") from None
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


