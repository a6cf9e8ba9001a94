"""JAX's persistent compilation cache and saved traced programs, so that a repeated command neither compiles nor traces again."""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np

__all__ = ["DEFAULT_CACHE_DIR", "compilation_cache_dir", "enable_compilation_cache", "exported"]

DEFAULT_CACHE_DIR = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "quadgait" / "jax"


def enable_compilation_cache(path: str | Path | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache at ``path`` (``$QUADGAIT_CACHE`` or ~/.cache/quadgait/jax).

    ``QUADGAIT_CACHE=off`` leaves it off. Returns the directory used, or None.
    """
    chosen = path if path is not None else os.environ.get("QUADGAIT_CACHE", DEFAULT_CACHE_DIR)
    if str(chosen).lower() in ("off", "0", "none", ""):
        return None
    directory = Path(chosen).expanduser()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # an unwritable cache is not an error: compile as usual
    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return directory


# --- traced programs saved to disk (jax.export), so that a new process skips tracing ----

EXPORT_SUBDIR = "exported"
_SOURCE = Path(__file__).resolve().parent


def compilation_cache_dir() -> Path | None:
    """The persistent compilation cache directory in use, or None when it is off."""
    current = jax.config.jax_compilation_cache_dir
    return Path(current) if current else None


@functools.lru_cache(maxsize=1)
def _source_hash() -> str:
    """sha256 of quadgait's files, read once per process (not again for every program)."""
    h = hashlib.sha256()
    for path in sorted(_SOURCE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _versions() -> list[str]:
    import jaxlib
    import mujoco

    return [jax.__version__, getattr(jaxlib, "__version__", "?"), mujoco.__version__]


def exported(fn: Callable[..., Any], args: Any, key: Any, name: str = "rollout") -> Callable[..., Any] | None:
    """``fn`` for the shapes of ``args``, as a ``jax.export`` program saved under the compilation cache.

    Tracing the fused rollout (MJX's Python) takes about 3-4 s of a cached first call;
    a saved program loads in milliseconds, and its compile is then served by the
    persistent cache. The file name hashes ``key`` (what else determines the program:
    body hash, settings), the argument shapes and dtypes, quadgait's source files and
    the jax / jaxlib / mujoco versions, so a changed program never loads a stale one.
    None when the cache is off (then the caller traces as usual). A file that does not
    load is replaced. Code patched at run time (not in quadgait's files) is not in the
    key: set ``QUADGAIT_CACHE=off`` when experimenting that way.
    """
    directory = compilation_cache_dir()
    if directory is None:
        return None
    from jax import export

    shapes = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(np.shape(x), x.dtype), args)
    signature = [repr(key), str(jax.tree_util.tree_structure(shapes)),
                 [(s.shape, str(s.dtype)) for s in jax.tree_util.tree_leaves(shapes)],
                 _source_hash(), _versions()]
    digest = hashlib.sha256(json.dumps(signature, default=str).encode()).hexdigest()[:32]
    path = directory / EXPORT_SUBDIR / f"{name}-{digest}.jaxexport"
    if path.exists():
        try:
            return export.deserialize(bytearray(path.read_bytes())).call
        except Exception:  # noqa: BLE001 - unreadable or from another version: export again
            pass
    try:
        program = export.export(jax.jit(fn))(*shapes)
        serialized = program.serialize()
    except Exception:  # noqa: BLE001 - a program jax.export cannot save: trace as usual
        return None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, delete=False, suffix=".part") as tmp:
            tmp.write(serialized)
        os.replace(tmp.name, path)  # atomic: a reader never sees half a file
    except OSError:
        pass  # an unwritable cache is not an error
    return program.call


def register_export_type(cls: type) -> None:
    """Let ``jax.export`` save programs whose arguments or results hold ``cls`` (a NamedTuple or a jax dataclass)."""
    from jax import export

    name = f"{cls.__module__}.{cls.__qualname__}"
    try:
        if issubclass(cls, tuple) and hasattr(cls, "_fields"):
            export.register_namedtuple_serialization(cls, serialized_name=name)
        else:  # jax.tree_util.register_dataclass: no auxiliary data
            export.register_pytree_node_serialization(
                cls, serialized_name=name, serialize_auxdata=lambda aux: b"", deserialize_auxdata=lambda raw: ()
            )
    except ValueError:  # registered already (a module reloaded)
        pass
