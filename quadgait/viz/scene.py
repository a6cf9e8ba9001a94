"""What one rendered frame shows: the cameras, the scene's additions, and the renderer that draws them.

:class:`FrameRenderer` holds one GL context (:func:`quadgait.viz.gl.make_context`), one
``MjrContext`` and one scene for one model and image size, and draws a qpos row per
:meth:`~FrameRenderer.render` call; :func:`quadgait.viz.render.frames` is its public
entry point. The context is current only while a frame is drawn, so frames may be drawn
in any thread, by one thread at a time.

Scene additions, as decor geoms of the scene only (the model is never changed; a
render-only copy gets a larger offscreen buffer or a smaller shadow map when needed):
the floor of the bundled model is a plain colour, so a camera that follows the trunk
would show no motion, and a world-fixed grid of lines is drawn on it (``grid`` metres
apart, ``grid=None`` for none); the linear (slide) joints have no geom between the
upper leg and the foot, so a thin rod is drawn along each (``rods=False`` for none);
and directional lights move with the trunk, so that its shadow is drawn wherever it is.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import mujoco
import numpy as np

from quadgait.errors import QuadgaitError
from quadgait.viz.gl import gl_backend, make_context, one_line, render_unavailable

__all__ = ["CAMERAS", "FrameRenderer", "make_camera", "model_and_trunk"]

# Preset cameras: all track the trunk (lookat = the subtree centre of mass of the
# trunk, i.e. of the whole robot). Azimuth in degrees from world +x; at 90 the camera
# looks along +y from the robot's right, so forward (+x) is to the image's right.
CAMERAS: dict[str, dict[str, float]] = {
    "track": {"distance": 1.0, "azimuth": 120.0, "elevation": -15.0},  # three-quarter, front right
    "side": {"distance": 1.0, "azimuth": 90.0, "elevation": -10.0},  # right side
    "back": {"distance": 1.0, "azimuth": 30.0, "elevation": -20.0},  # three-quarter, rear right
}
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


def model_and_trunk(body: Any) -> tuple[mujoco.MjModel, int]:
    """The MjModel and trunk body id of a Body (or a BodyBatch's base), or of a bare MjModel (body "trunk")."""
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


def make_camera(camera: str | int | mujoco.MjvCamera, model: mujoco.MjModel, trunk: int) -> mujoco.MjvCamera:
    """The MjvCamera of ``camera``: a preset of :data:`CAMERAS` (tracking ``trunk``), a camera of the
    model by name or id (fixed), or an MjvCamera as it is. QuadgaitError for any other."""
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


class FrameRenderer:
    """One GL context, MjrContext and scene for one model and image size.

    Made by :func:`quadgait.viz.render.frames` from checked arguments; raises
    :class:`~quadgait.viz.gl.RenderUnavailable` when no context can be made. Free it
    with :meth:`close`.
    """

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
        backend = gl_backend()
        try:
            self._ctx = make_context(backend, width, height)
            with self._ctx.as_current():
                self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
                mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
                if self._con.currentBuffer != mujoco.mjtFramebuffer.mjFB_OFFSCREEN:
                    raise RuntimeError("the offscreen framebuffer is not supported")
        except Exception as e:
            self.close()
            raise render_unavailable(backend, str(e) if isinstance(e, RuntimeError) else one_line(e)) from None
        extra = (2 * _GRID_MAX_LINES if grid else 0) + (len(self.slides) if rods else 0)
        self.scene = mujoco.MjvScene(model, maxgeom=model.ngeom + model.nsite + 100 + extra)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._buf = np.empty((height, width, 3), np.uint8)

    def render(self, qpos: np.ndarray) -> np.ndarray:
        """The RGB image ([height, width, 3] uint8) of the model at ``qpos``."""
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
        """Free the MjrContext and the GL context (best effort; safe to call twice)."""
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
