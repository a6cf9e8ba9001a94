"""The files bundled with the package (``quadgait/assets``), found through :mod:`importlib.resources`.

- ``quadruped.xml``: the body, the one-body campaign's headline body (docs/model.md, the body);
- ``speed_schedule.toml``: the speed schedule of the bundled body, with its one k2 (docs/headline.md);
- ``speed_schedule_walktrot.toml``, ``speed_schedule_gallop.toml``: named body variants with their
  schedules, each body in its [body] table: the walk-trot body (bundled before 0.6) and the gallop
  body (docs/gallery.md);
- ``demo_sweep.toml``: the demo's sweep;
- ``gaits/<gait>.toml``: the gait gallery's parameter files.

A file argument that names no existing file is looked up here, relative to ``assets``: so
``--params gaits/trot.toml`` or ``--schedule speed_schedule_gallop.toml`` work from any directory
and from an installed wheel.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["asset", "bundled", "find", "bundled_like"]


def asset(*parts: str) -> Path:
    """The path of a bundled file, e.g. ``asset("gaits", "trot.toml")``.

    The package is installed as files (not zipped), so the resource is a real path.
    """
    return Path(str(resources.files("quadgait").joinpath("assets", *parts)))


def bundled(sub: str = "", pattern: str = "*.toml") -> list[Path]:
    """The bundled files under ``assets/<sub>`` matching ``pattern``, sorted."""
    return sorted((asset(sub) if sub else asset()).glob(pattern))


def find(path: str | Path) -> Path:
    """``path`` itself if it exists, else the bundled file of that relative name if there is one, else ``path``
    (so that the caller's own read reports the missing file)."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    inside = asset(*p.parts)
    return inside if inside.is_file() else p


def bundled_like(path: str | Path) -> list[str]:
    """The bundled files a missing relative ``path`` may have meant: those of its folder with its suffix
    (e.g. ``gaits/*.toml`` for ``gaits/nope.toml``), as relative names; [] for an absolute path."""
    p = Path(path)
    if p.is_absolute() or not p.suffix:
        return []
    sub = str(p.parent) if str(p.parent) != "." else ""
    folder = asset(sub) if sub else asset()
    if not folder.is_dir():
        return []
    return [str(Path(sub) / f.name) if sub else f.name for f in bundled(sub, "*" + p.suffix)]
