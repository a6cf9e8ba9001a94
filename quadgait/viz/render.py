"""Offscreen rendering of recorded rollouts: frames, GIF / MP4 videos.

The public entry points. :func:`frames` renders one RGB image per qpos row with a camera
that follows the trunk; :func:`write_video` writes frames to ``.gif`` (Pillow) or
``.mp4`` (the optional ``imageio-ffmpeg``, which ships its own ffmpeg binary);
:func:`render_rollout` does both for one set of a rollout simulated with
``SimConfig(record_qpos=True)``.

Where the rest lives:

- :mod:`quadgait.viz.scene`: what a frame shows (the preset :data:`CAMERAS`, the floor
  grid, the rods along the slide joints, lights that follow the trunk) and the
  renderer object that draws it.
- :mod:`quadgait.viz.gl`: the OpenGL context, its backend from ``MUJOCO_GL`` (``egl`` by
  default on Linux) read when rendering starts, and why it is made there rather than by
  :class:`mujoco.Renderer`; :class:`RenderUnavailable` and :func:`rendering_available`.

Those names that callers use are re-exported here (``render.CAMERAS``,
``render.RenderUnavailable``, ``render.rendering_available``).

When no GL context can be created, :func:`frames` and :func:`render_rollout` raise
:class:`RenderUnavailable` with a one-line reason. Each :func:`frames` call has its own
GL context, current only while a frame is drawn: its iterator may be consumed in any
thread, by one thread at a time.
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quadgait.errors import QuadgaitError
from quadgait.viz.gl import RenderUnavailable, rendering_available, spawning
from quadgait.viz.scene import CAMERAS, FrameRenderer, make_camera, model_and_trunk

__all__ = [
    "RenderUnavailable",
    "CAMERAS",
    "VIDEO_SUFFIXES",
    "rendering_available",
    "frames",
    "write_video",
    "render_rollout",
]

VIDEO_SUFFIXES = (".gif", ".mp4")
MAX_SIZE = 4096  # pixels, each of width and height
_DEFAULT_FPS = 30.0


# --- frames ----------------------------------------------------------------------------


def _check_size(width: int, height: int) -> tuple[int, int]:
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= MAX_SIZE:
            raise QuadgaitError(f"image {name} must be an integer in 1..{MAX_SIZE}, got {v!r}")
    return int(width), int(height)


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
    model, trunk = model_and_trunk(body)
    width, height = _check_size(width, height)
    if grid is not None:
        if isinstance(grid, bool) or not isinstance(grid, numbers.Real) or not (math.isfinite(grid) and grid > 0):
            raise QuadgaitError(f"grid spacing must be a positive number of metres or None, got {grid!r}")
        if grid < 0.01:
            raise QuadgaitError(f"grid spacing must be at least 0.01 m, got {grid}")
    q = _check_qpos(qpos, model.nq)
    cam = make_camera(camera, model, trunk)
    renderer = FrameRenderer(model, trunk, width, height, cam, grid, bool(rods))
    return _iterate(renderer, q)


def _iterate(renderer: FrameRenderer, q: np.ndarray) -> Iterator[np.ndarray]:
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
    with spawning():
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
