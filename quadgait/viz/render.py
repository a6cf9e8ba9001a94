"""Offscreen rendering of recorded rollouts: frames, GIF / MP4 videos.

:func:`frames` renders one RGB image per qpos row with a camera that follows the
trunk; :func:`write_video` writes frames to ``.gif`` (Pillow) or ``.mp4`` (the optional
``imageio-ffmpeg``, which ships its own ffmpeg binary); :func:`render_rollout` does both
for one set of a rollout simulated with ``SimConfig(record_qpos=True)``.

Scene additions, as decor geoms of the scene only (the model is never changed; a
render-only copy gets a larger offscreen buffer or a smaller shadow map when needed):
the floor of the bundled model is a plain colour, so a camera that follows the trunk
would show no motion, and a world-fixed grid of lines is drawn on it (``grid`` metres
apart, ``grid=None`` for none); the linear (slide) joints have no geom between the
upper leg and the foot, so a thin rod is drawn along each (``rods=False`` for none);
and directional lights move with the trunk, so that its shadow is drawn wherever it is.

OpenGL backend. The GL context is created here, not by :class:`mujoco.Renderer`, from
the ``MUJOCO_GL`` environment variable read when rendering starts: ``egl`` (the
default on Linux: headless, Mesa's libEGL or a GPU driver's), ``osmesa``, or
``glfw``/``glx`` (needs a display). MuJoCo's own :class:`mujoco.Renderer` picks its
backend once, at ``import mujoco`` (which ``import quadgait`` does), so code that also
uses :class:`mujoco.Renderer` directly must set ``MUJOCO_GL`` before importing mujoco or
quadgait; this module's ``os.environ.setdefault("MUJOCO_GL", "egl")`` on Linux comes too
late for that (the package has imported mujoco by then) and only passes the default on
to processes started later.

When no context can be created, rendering raises :class:`RenderUnavailable` with a
one-line reason; :func:`rendering_available` probes once, in a subprocess (a failed
attempt leaves PyOpenGL bound to the failed platform in the process that made it).

Each :func:`frames` call has its own GL context, current only while a frame is drawn:
its iterator may be consumed in any thread, by one thread at a time.
"""

from __future__ import annotations

import os
import platform
import sys

if platform.system() == "Linux":
    # Before mujoco creates any GL context (see the module docstring for its limits).
    os.environ.setdefault("MUJOCO_GL", "egl")

import contextlib
import copy
import ctypes
import ctypes.util
import functools
import inspect
import math
import numbers
import subprocess
import tempfile
import textwrap
import warnings
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quadgait.errors import QuadgaitError

__all__ = [
    "RenderUnavailable",
    "CAMERAS",
    "VIDEO_SUFFIXES",
    "rendering_available",
    "frames",
    "write_video",
    "render_rollout",
]

# Preset cameras: all track the trunk (lookat = the subtree centre of mass of the
# trunk, i.e. of the whole robot). Azimuth in degrees from world +x; at 90 the camera
# looks along +y from the robot's right, so forward (+x) is to the image's right.
CAMERAS: dict[str, dict[str, float]] = {
    "track": {"distance": 1.0, "azimuth": 120.0, "elevation": -15.0},  # three-quarter, front right
    "side": {"distance": 1.0, "azimuth": 90.0, "elevation": -10.0},  # right side
    "back": {"distance": 1.0, "azimuth": 30.0, "elevation": -20.0},  # three-quarter, rear right
}
VIDEO_SUFFIXES = (".gif", ".mp4")
MAX_SIZE = 4096  # pixels, each of width and height
_GRID_RGBA = np.array([0.45, 0.5, 0.55, 1.0], np.float32)
_GRID_LINE_PX = 1.5  # grid line width (pixels)
_GRID_REACH = 2.0  # grid half-width, in camera distances (at least 2 m)
_GRID_HEIGHT = 0.0005  # above the floor plane, against z-fighting (m)
_GRID_MAX_LINES = 400  # per direction
# Shadow map size (texels): the model's 4096 costs about 3x the whole frame in software GL;
# 1024 over the shadow region (about 1 m around the trunk) is still about 1 mm a texel.
_SHADOW_SIZE = 1024
_ROD_RGBA = np.array([0.6, 0.6, 0.65, 1.0], np.float32)
_ROD_RADIUS = 0.006  # m
_DEFAULT_FPS = 30.0
_INSTALL_HINT = (
    "install Mesa's EGL (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) "
    "or set MUJOCO_GL=osmesa (Debian: libosmesa6)"
)


class RenderUnavailable(QuadgaitError):
    """No OpenGL context can be created for offscreen rendering."""


@contextlib.contextmanager
def _spawning() -> Iterator[None]:
    """Silence JAX's warning on os.fork(): each fork here is followed at once by exec."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        yield


# --- GL context ------------------------------------------------------------------------
# _loadable, _one_line, _gl_context and _probe_here use only the standard library and
# mujoco: the subprocess probe of rendering_available() runs their source as they are.

_DISABLED = ("disable", "disabled", "off", "false", "0")


def _gl_backend() -> str:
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


def _gl_context(backend: str, width: int, height: int) -> Any:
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
        raise RuntimeError(_one_line(e)) from e


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _unavailable(backend: str, reason: str) -> RenderUnavailable:
    hint = "unset MUJOCO_GL or set it to egl" if backend in _DISABLED else _INSTALL_HINT
    reason = reason.rstrip(". ")
    return RenderUnavailable(f"offscreen rendering unavailable (MUJOCO_GL={backend}): {reason}; {hint}")


def _probe_here(backend: str) -> str:
    """Create a context and an MjrContext on a tiny model; the GL renderer's name (or RuntimeError)."""
    ctx = _gl_context(backend, 16, 16)
    try:
        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
        with ctx.as_current():
            try:
                con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
            except Exception as e:
                raise RuntimeError(_one_line(e)) from e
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
            inspect.getsource(f) for f in (_loadable, _one_line, _gl_context, _probe_here)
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
        with _spawning():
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
    backend = _gl_backend()
    ok, reason = _probe(backend)
    if ok:
        return True, reason
    return False, str(_unavailable(backend, reason))


# --- rendering -------------------------------------------------------------------------


def _model_and_trunk(body: Any) -> tuple[mujoco.MjModel, int]:
    """The MjModel and trunk body id of a Body, or of a bare MjModel (body "trunk")."""
    if isinstance(body, mujoco.MjModel):
        trunk = mujoco.mj_name2id(body, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        return body, (trunk if trunk >= 0 else min(1, body.nbody - 1))
    model = getattr(body, "mj_model", None)
    if model is None and hasattr(body, "base"):  # a BodyBatch: its base body
        body = body.base
        model = body.mj_model
    if not isinstance(model, mujoco.MjModel):
        raise QuadgaitError(f"render needs a Body or mujoco.MjModel, got {type(body).__name__}")
    return model, int(body.trunk_body)


def _check_size(width: int, height: int) -> tuple[int, int]:
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= MAX_SIZE:
            raise QuadgaitError(f"image {name} must be an integer in 1..{MAX_SIZE}, got {v!r}")
    return int(width), int(height)


def _camera(camera: str | int | mujoco.MjvCamera, model: mujoco.MjModel, trunk: int) -> mujoco.MjvCamera:
    if isinstance(camera, mujoco.MjvCamera):
        return camera
    cam = mujoco.MjvCamera()
    if isinstance(camera, str) and camera in CAMERAS:
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = trunk
        for k, v in CAMERAS[camera].items():
            setattr(cam, k, v)
        return cam
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) if isinstance(camera, str) else camera
    if isinstance(cid, bool) or not isinstance(cid, (int, np.integer)) or not 0 <= cid < model.ncam:
        presets = ", ".join(CAMERAS)
        raise QuadgaitError(f"unknown camera {camera!r}: use one of {presets}, a camera of the model, or an MjvCamera")
    cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
    cam.fixedcamid = int(cid)
    return cam


_ZEROS, _EYE = np.zeros(3), np.eye(3).ravel()


def _add_connector(scn: mujoco.MjvScene, kind: int, width: float, start: np.ndarray, end: np.ndarray,
                   rgba: np.ndarray) -> None:
    """Append a decoration geom (capsule or GL line) from ``start`` to ``end`` to the scene."""
    geom = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(geom, kind, _ZEROS, _ZEROS, _EYE, rgba)
    mujoco.mjv_connector(geom, kind, width, start, end)
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    scn.ngeom += 1


class _Renderer:
    """One GL context, MjrContext and scene for one model and image size."""

    def __init__(
        self,
        model: mujoco.MjModel,
        trunk: int,
        width: int,
        height: int,
        camera: mujoco.MjvCamera,
        grid: float | None,
        rods: bool,
    ):
        self._ctx = None
        self._con = None
        vis = model.vis
        if width > vis.global_.offwidth or height > vis.global_.offheight or vis.quality.shadowsize > _SHADOW_SIZE:
            model = copy.copy(model)  # a deep copy (mj_copyModel): the caller's model is not changed
            model.vis.global_.offwidth = max(width, vis.global_.offwidth)
            model.vis.global_.offheight = max(height, vis.global_.offheight)
            model.vis.quality.shadowsize = min(_SHADOW_SIZE, vis.quality.shadowsize)
        self.model = model
        self.trunk = trunk
        self.data = mujoco.MjData(model)
        self.width, self.height = width, height
        self.camera = camera
        self.grid = grid
        self.rods = rods
        slide = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_SLIDE)
        self.slides = [(int(j), int(model.jnt_qposadr[j])) for j in slide]
        self.option = mujoco.MjvOption()
        backend = _gl_backend()
        try:
            self._ctx = _gl_context(backend, width, height)
            with self._ctx.as_current():
                self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
                mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
                if self._con.currentBuffer != mujoco.mjtFramebuffer.mjFB_OFFSCREEN:
                    raise RuntimeError("the offscreen framebuffer is not supported")
        except Exception as e:
            self.close()
            raise _unavailable(backend, str(e) if isinstance(e, RuntimeError) else _one_line(e)) from None
        extra = (2 * _GRID_MAX_LINES if grid else 0) + (len(self.slides) if rods else 0)
        self.scene = mujoco.MjvScene(model, maxgeom=model.ngeom + model.nsite + 100 + extra)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._buf = np.empty((height, width, 3), np.uint8)

    def render(self, qpos: np.ndarray) -> np.ndarray:
        d = self.data
        d.qpos[:] = qpos
        mujoco.mj_forward(self.model, d)
        mujoco.mjv_updateScene(
            self.model, d, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene
        )
        self._follow_lights()
        if self.rods:
            self._add_rods()
        if self.grid:
            self._add_grid()
        with self._ctx.as_current():  # current only while drawing: any one thread may iterate
            mujoco.mjr_render(self.rect, self.scene, self._con)
            mujoco.mjr_readPixels(self._buf, None, self.rect, self._con)
        return np.flipud(self._buf).copy()  # GL rows run bottom-up

    def _follow_lights(self) -> None:
        """Directional lights move with the trunk, so that its shadow map covers it."""
        x, y = self.data.xpos[self.trunk][:2]
        for i in range(self.scene.nlight):
            light = self.scene.lights[i]
            if not light.headlight and light.type == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL:
                light.pos[0] += x
                light.pos[1] += y

    def _add_rods(self) -> None:
        """A rod along each slide joint, from its zero position to the body (the model has no geom there)."""
        scn, d = self.scene, self.data
        for j, adr in self.slides:
            q = float(d.qpos[adr] - self.model.qpos0[adr])
            if abs(q) < 1e-6 or scn.ngeom >= scn.maxgeom:
                continue
            start = d.xanchor[j]  # a slide joint's anchor stays where its body is at zero extension
            end = start + d.xaxis[j] * q
            _add_connector(scn, mujoco.mjtGeom.mjGEOM_CAPSULE, _ROD_RADIUS, start, end, _ROD_RGBA)

    def _add_grid(self) -> None:
        """World-fixed floor lines ``grid`` m apart, in a square around the trunk.

        GL lines, not thin boxes: several times cheaper in software GL (Mesa llvmpipe).
        """
        scn, g = self.scene, float(self.grid)
        centre = self.data.xpos[self.trunk]
        distance = float(self.camera.distance) if self.camera.type == mujoco.mjtCamera.mjCAMERA_TRACKING else 1.0
        n = min((_GRID_MAX_LINES - 1) // 2, int(math.ceil(_GRID_REACH * max(1.0, distance) / g)))
        for axis in (0, 1):  # lines at fixed world x (axis 0), then at fixed world y (axis 1)
            first = round(float(centre[axis]) / g) * g
            along = float(centre[1 - axis])
            for k in range(-n, n + 1):
                if scn.ngeom >= scn.maxgeom:
                    return
                start = np.array([0.0, 0.0, _GRID_HEIGHT])
                start[axis] = first + k * g
                end = start.copy()
                start[1 - axis] = along - n * g
                end[1 - axis] = along + n * g
                _add_connector(scn, mujoco.mjtGeom.mjGEOM_LINE, _GRID_LINE_PX, start, end, _GRID_RGBA)

    def close(self) -> None:
        if self._con is not None:
            try:
                if self._ctx is not None:
                    with self._ctx.as_current():
                        self._con.free()
                else:
                    self._con.free()
            except Exception:  # noqa: BLE001 - best effort while tearing down
                pass
            self._con = None
        if self._ctx is not None:
            try:
                self._ctx.free()
            except Exception:  # noqa: BLE001
                pass
            self._ctx = None

    def __del__(self) -> None:
        self.close()


def _check_qpos(qpos: Any, nq: int) -> np.ndarray:
    q = np.asarray(qpos, dtype=np.float64)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != nq:
        raise QuadgaitError(f"qpos must be [S, {nq}] (the model's nq), got shape {np.shape(qpos)}")
    bad = ~np.all(np.isfinite(q), axis=1)
    if bad.any():
        raise QuadgaitError(f"qpos row {int(np.argmax(bad))} is not finite")
    return q


def frames(
    body: Any,
    qpos: Any,
    *,
    width: int = 480,
    height: int = 320,
    camera: str | int | mujoco.MjvCamera = "track",
    grid: float | None = 0.1,
    rods: bool = True,
) -> Iterator[np.ndarray]:
    """RGB frames ([height, width, 3] uint8), one per row of ``qpos`` ([S, nq] or [nq]).

    ``body`` is a :class:`~quadgait.body.Body` (or a bare ``mujoco.MjModel``).
    ``camera``: a preset of :data:`CAMERAS` (all track the trunk; ``"track"`` is a
    three-quarter view from the front right at 1 m, 15 deg down), a camera of the
    model by name or id, or a ``mujoco.MjvCamera``. ``grid``: spacing in metres of
    the world-fixed floor lines drawn so that motion shows, ``None`` for none.
    ``rods``: draw each slide (linear) joint's extension as a thin rod, from where
    its body sits at zero extension to where it is; the bundled model has no geom
    there, so without rods the feet look detached from the upper legs.

    The GL context is created now (raising :class:`RenderUnavailable` if it cannot
    be); frames are rendered lazily as the iterator is consumed, and the context is
    freed when it is exhausted or closed.
    """
    model, trunk = _model_and_trunk(body)
    width, height = _check_size(width, height)
    if grid is not None:
        if isinstance(grid, bool) or not isinstance(grid, numbers.Real) or not (math.isfinite(grid) and grid > 0):
            raise QuadgaitError(f"grid spacing must be a positive number of metres or None, got {grid!r}")
        if grid < 0.01:
            raise QuadgaitError(f"grid spacing must be at least 0.01 m, got {grid}")
    q = _check_qpos(qpos, model.nq)
    cam = _camera(camera, model, trunk)
    renderer = _Renderer(model, trunk, width, height, cam, grid, bool(rods))
    return _iterate(renderer, q)


def _iterate(renderer: _Renderer, q: np.ndarray) -> Iterator[np.ndarray]:
    try:
        for row in q:
            yield renderer.render(row)
    finally:
        renderer.close()


# --- video files -----------------------------------------------------------------------


def _have_ffmpeg() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def write_video(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float) -> Path:
    """Write RGB frames ([H, W, 3] uint8, all one size) to ``path``, atomically.

    ``.gif`` via Pillow (frame delays in whole centiseconds, alternated so that the
    mean rate is ``fps``; most viewers slow delays under 20 ms, i.e. above 50 fps);
    ``.mp4`` (H.264, yuv420p) via the optional ``imageio-ffmpeg``; an odd width or
    height is padded by one edge pixel, which H.264 4:2:0 needs. Written to a temporary
    name in the same folder (created if missing), then renamed. Returns the path.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise QuadgaitError(f"video file {str(p)!r} must end in {' or '.join(VIDEO_SUFFIXES)}")
    fps = _positive("fps", fps)
    if suffix == ".mp4" and not _have_ffmpeg():
        raise QuadgaitError(
            "writing .mp4 needs the package imageio-ffmpeg (pip install imageio-ffmpeg); or write a .gif"
        )
    it = iter(frames)
    try:
        first = next(it)
    except StopIteration:
        raise QuadgaitError("no frames to write") from None
    first = _check_frame(first, None, 0)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise QuadgaitError(f"cannot create folder {str(p.parent)!r}: {e.strerror}") from None
    fd, tmp_name = tempfile.mkstemp(dir=p.parent, prefix=f".{p.stem}.", suffix=f".tmp{suffix}")
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        if suffix == ".gif":
            _write_gif(tmp, first, it, fps)
        else:
            _write_mp4(tmp, first, it, fps)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


def _positive(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (math.isfinite(v) and v > 0):
        raise QuadgaitError(f"{name} must be a positive number, got {v!r}")
    return float(v)


def _check_frame(f: Any, shape: tuple[int, ...] | None, k: int) -> np.ndarray:
    a = np.asarray(f)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise QuadgaitError(f"frame {k} must be an [H, W, 3] uint8 RGB array, got {a.dtype} {a.shape}")
    if shape is not None and a.shape != shape:
        raise QuadgaitError(f"frame {k} is {a.shape}, the first frame {shape}: all frames must be one size")
    return a


def _gif_delays(n: int, fps: float) -> list[int]:
    """Per-frame delays (ms, whole centiseconds) whose running sum tracks k / fps."""
    ticks = [round(k * 100.0 / fps) for k in range(n + 1)]
    return [max(1, ticks[k + 1] - ticks[k]) * 10 for k in range(n)]


def _write_gif(tmp: Path, first: np.ndarray, rest: Iterator[np.ndarray], fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(first)]
    for k, f in enumerate(rest, start=1):
        images.append(Image.fromarray(_check_frame(f, first.shape, k)))
    images[0].save(
        tmp,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=_gif_delays(len(images), fps),
        loop=0,
        optimize=False,
    )


def _write_mp4(tmp: Path, first: np.ndarray, rest: Iterator[np.ndarray], fps: float) -> None:
    import imageio_ffmpeg

    h, w = first.shape[:2]
    pad = ((0, h % 2), (0, w % 2), (0, 0))
    writer = imageio_ffmpeg.write_frames(
        str(tmp),
        (w + w % 2, h + h % 2),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        quality=None,
        macro_block_size=1,
        output_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart"],
        ffmpeg_log_level="error",
    )
    with _spawning():
        writer.send(None)  # starts ffmpeg
    try:
        k, f = 0, first
        while True:
            if pad[0][1] or pad[1][1]:
                f = np.pad(f, pad, mode="edge")
            writer.send(np.ascontiguousarray(f))
            try:
                f = _check_frame(next(rest), first.shape, k + 1)
            except StopIteration:
                break
            k += 1
    finally:
        writer.close()


# --- rollouts --------------------------------------------------------------------------


def _variant_model(body: Any, values: Mapping[str, Any], index: int) -> Any:
    """What to render set ``index`` with: the body, or a copy of its model with the set's body variant.

    ``values`` is ``rollout.body_values`` (body parameter -> [B]), applied by
    :func:`quadgait.body.variant_model` as :func:`quadgait.body.variants` does.
    """
    from quadgait import body as B

    base = body.base if hasattr(body, "base") else body
    if not values:
        return base
    return B.variant_model(base, {name: float(np.asarray(v)[index]) for name, v in values.items()})


def render_rollout(
    rollout: Any,
    body: Any,
    path: str | os.PathLike,
    *,
    index: int = 0,
    fps: float | None = None,
    speed: float = 1.0,
    width: int = 480,
    height: int = 320,
    camera: str | int | mujoco.MjvCamera = "track",
    grid: float | None = 0.1,
    rods: bool = True,
) -> Path:
    """Render set ``index`` of a rollout simulated with ``SimConfig(record_qpos=True)``.

    ``body``: the :class:`~quadgait.body.Body` (or :class:`~quadgait.body.BodyBatch`)
    it was simulated with, the bundled body if None; a set's body variant
    (``rollout.body_values``) is applied to it. The video plays at ``speed`` x real
    time (0.25: four times slower) at about ``fps`` frames per second (default 30,
    at most the recording rate): every k-th recorded sample is used and the written
    rate is exactly ``speed / (k * record_dt)``. A set that diverged is rendered up to
    its last finite sample. Returns the path written (``.gif`` or ``.mp4``).
    """
    from quadgait.body import default_body

    qpos = getattr(getattr(rollout, "recording", None), "qpos", None)
    if qpos is None:
        raise QuadgaitError("render_rollout needs a Rollout (from quadgait.simulate)")
    qpos = np.asarray(qpos)
    if qpos.ndim != 3 or qpos.shape[-1] == 0:
        raise QuadgaitError(
            "this rollout has no recorded qpos: simulate it with SimConfig(record_qpos=True) to render it"
        )
    n_sets, n_samples = qpos.shape[:2]
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not -n_sets <= index < n_sets:
        raise QuadgaitError(f"index must be an integer in 0..{n_sets - 1}, got {index!r}")
    index = int(index) % n_sets
    speed = _positive("speed", speed)
    target = _positive("fps", _DEFAULT_FPS if fps is None else fps)
    dt = float(rollout.record_dt)
    step = max(1, int(round(speed / (target * dt))))
    q = qpos[index]
    finite = np.all(np.isfinite(q), axis=1)
    if not finite.all():
        q = q[: int(np.argmin(finite))]
    q = q[::step]
    if len(q) == 0:
        raise QuadgaitError(f"set {index} has no finite recorded qpos (it diverged at once)")
    base = body if body is not None else default_body()
    model = _variant_model(base, getattr(rollout, "body_values", None) or {}, index)
    images = frames(model, q, width=width, height=height, camera=camera, grid=grid, rods=rods)
    return write_video(path, images, speed / (step * dt))
