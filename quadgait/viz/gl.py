"""The OpenGL context of offscreen rendering: which backend, making a context, and whether one can be made.

:mod:`quadgait.viz.render` draws through a GL context made here (:func:`make_context`),
not by :class:`mujoco.Renderer`, because the backend is read from the ``MUJOCO_GL``
environment variable when rendering starts (:func:`gl_backend`): ``egl`` (the default
on Linux: headless, Mesa's libEGL or a GPU driver's), ``osmesa``, or ``glfw``/``glx``
(needs a display). MuJoCo's own :class:`mujoco.Renderer` picks its backend once, at
``import mujoco`` (which ``import quadgait`` does; with ``MUJOCO_GL`` unset that is GLFW,
which fails without a display), and leaves its context current on the thread that made
it. Code that also uses :class:`mujoco.Renderer` directly must set ``MUJOCO_GL`` before
importing mujoco or quadgait; this module's ``os.environ.setdefault("MUJOCO_GL", "egl")``
on Linux comes too late for that (the package has imported mujoco by then) and only
passes the default on to processes started later.

When no context can be made, rendering raises :class:`RenderUnavailable` with a
one-line reason (:func:`render_unavailable`); :func:`rendering_available` probes once
per backend, in a subprocess, because a failed attempt leaves PyOpenGL bound to the
failed platform in the process that made it.
"""

from __future__ import annotations

import os
import platform

if platform.system() == "Linux":
    # Before mujoco creates any GL context (see the module docstring for its limits).
    os.environ.setdefault("MUJOCO_GL", "egl")

import contextlib
import ctypes
import ctypes.util
import functools
import inspect
import subprocess
import sys
import textwrap
import warnings
from collections.abc import Iterator
from typing import Any

import mujoco

from quadgait.errors import QuadgaitError

__all__ = [
    "RenderUnavailable",
    "rendering_available",
    "gl_backend",
    "make_context",
    "render_unavailable",
    "one_line",
    "spawning",
]

_INSTALL_HINT = (
    "install Mesa's EGL (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) "
    "or set MUJOCO_GL=osmesa (Debian: libosmesa6)"
)


class RenderUnavailable(QuadgaitError):
    """No OpenGL context can be created for offscreen rendering."""


@contextlib.contextmanager
def spawning() -> Iterator[None]:
    """Silence JAX's warning on os.fork() where each fork is followed at once by exec (a probe, ffmpeg)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        yield


# _loadable, one_line, make_context and _probe_here use only the standard library and
# mujoco: the subprocess probe of rendering_available() runs their source as they are.

_DISABLED = ("disable", "disabled", "off", "false", "0")


def gl_backend() -> str:
    """The GL backend rendering uses now: MUJOCO_GL, or the platform's headless default."""
    gl = os.environ.get("MUJOCO_GL", "").strip().lower()
    if gl in ("", "enable", "enabled", "on", "true", "1"):
        system = platform.system()
        gl = "egl" if system == "Linux" else "cgl" if system == "Darwin" else "glfw"
    return gl


def _loadable(*names: str) -> bool:
    """Whether one of the shared libraries (file names, or bare names for find_library) loads."""
    for name in names:
        path = name if "." in name else ctypes.util.find_library(name)
        if path:
            try:
                ctypes.CDLL(path)
                return True
            except OSError:
                pass
    return False


def make_context(backend: str, width: int, height: int) -> Any:
    """A GL context of ``backend`` (use it inside ``as_current()``); RuntimeError with the reason if none."""
    if backend in _DISABLED:
        raise RuntimeError(f"MUJOCO_GL={backend} disables rendering")
    try:
        if backend == "egl":
            if not _loadable("libEGL.so.1", "EGL"):
                raise RuntimeError("libEGL not found")
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            if not _loadable("libOSMesa.so.8", "libOSMesa.so.6", "OSMesa"):
                raise RuntimeError("libOSMesa not found")
            from mujoco.osmesa import GLContext
        elif backend in ("glfw", "glx", "wgl"):
            from mujoco.glfw import GLContext
        elif backend == "cgl":
            from mujoco.cgl import GLContext
        else:
            raise RuntimeError(f"unknown MUJOCO_GL backend {backend!r} (egl, osmesa, glfw, glx, cgl)")
        ctx = GLContext(width, height)
        with ctx.as_current():  # fails here, not later, where the context is unusable
            pass
        return ctx
    except RuntimeError:
        raise
    except Exception as e:  # ImportError, mujoco.FatalError, PyOpenGL errors, ...
        raise RuntimeError(one_line(e)) from e


def one_line(e: BaseException) -> str:
    """An exception as one line: ``"TypeName: message"`` with its whitespace collapsed."""
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def render_unavailable(backend: str, reason: str) -> RenderUnavailable:
    """The :class:`RenderUnavailable` for ``backend`` failing with ``reason``: one line, with what to install."""
    hint = "unset MUJOCO_GL or set it to egl" if backend in _DISABLED else _INSTALL_HINT
    reason = reason.rstrip(". ")
    return RenderUnavailable(f"offscreen rendering unavailable (MUJOCO_GL={backend}): {reason}; {hint}")


def _probe_here(backend: str) -> str:
    """Create a context and an MjrContext on a tiny model; the GL renderer's name (or RuntimeError)."""
    ctx = make_context(backend, 16, 16)
    try:
        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
        with ctx.as_current():
            try:
                con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
            except Exception as e:
                raise RuntimeError(one_line(e)) from e
            con.free()
            try:
                from OpenGL import GL

                name = GL.glGetString(GL.GL_RENDERER)
                return name.decode(errors="replace") if isinstance(name, bytes) else str(name or "")
            except Exception:  # noqa: BLE001 - the name is only informative
                return ""
    finally:
        ctx.free()


_PROBE_MAIN = """
import sys
try:
    name = _probe_here(sys.argv[1])
except RuntimeError as e:
    print("unavailable:", " ".join(str(e).split()))
    sys.exit(3)
print("ok:", " ".join(name.split()))
"""


def _available(backend: str, renderer: str) -> str:
    return f"MUJOCO_GL={backend} ({renderer})" if renderer else f"MUJOCO_GL={backend}"


@functools.lru_cache(maxsize=None)
def _probe(backend: str) -> tuple[bool, str]:
    try:
        source = "\n\n".join(
            inspect.getsource(f) for f in (_loadable, one_line, make_context, _probe_here)
        )
    except (OSError, TypeError):  # no source (frozen install): probe in this process
        try:
            return True, _available(backend, _probe_here(backend))
        except RuntimeError as e:
            return False, str(e)
    header = (
        "from __future__ import annotations\n"
        "import ctypes, ctypes.util, os, platform\n"
        "import mujoco\n"
        f"_DISABLED = {_DISABLED!r}\n"
    )
    code = header + source + textwrap.dedent(_PROBE_MAIN)
    # The child's `import mujoco` must not load a GL backend itself (with MUJOCO_GL=osmesa
    # and no libOSMesa, or an invalid value, the import fails): the probe makes the context.
    env = dict(os.environ, MUJOCO_GL="disable")
    try:
        with spawning():
            res = subprocess.run(
                [sys.executable, "-c", code, backend], env=env, capture_output=True, text=True, timeout=120
            )
    except subprocess.TimeoutExpired:
        return False, "the rendering probe timed out after 120 s"
    except OSError as e:
        return False, f"cannot start the rendering probe: {e.strerror}"
    lines = res.stdout.strip().splitlines()
    last = lines[-1] if lines else ""
    if res.returncode == 0 and last.startswith("ok:"):
        return True, _available(backend, last[len("ok:") :].strip())
    if last.startswith("unavailable:"):
        return False, last[len("unavailable:") :].strip()
    if res.returncode < 0:
        return False, f"the rendering probe died with signal {-res.returncode}"
    err = res.stderr.strip().splitlines()
    return False, f"the rendering probe failed (exit {res.returncode}): {err[-1] if err else 'no message'}"


def rendering_available() -> tuple[bool, str]:
    """Whether an offscreen GL context can be created: ``(True, "MUJOCO_GL=egl (<GL renderer>)")``
    or ``(False, <the one-line RenderUnavailable message>)``.

    Probes once per backend (``MUJOCO_GL``) and process, in a subprocess (under a
    second), so that a failed attempt leaves this process's PyOpenGL untouched.
    """
    backend = gl_backend()
    ok, reason = _probe(backend)
    if ok:
        return True, reason
    return False, str(render_unavailable(backend, reason))
