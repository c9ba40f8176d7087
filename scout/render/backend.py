"""The pyrender backend: one scene per object, built once and reused for every view and lighting.

Images: RGB uint8 on a plain white background (``BACKGROUND_RGB``), no ground plane; depth float32 z-depth
in metres (0 = background); mask = depth > 0 exactly. Pixel (row, col) samples the ray through
(col + 0.5, row + 0.5) in ``K``'s pixel coordinates (OpenGL's pixel centres, as COLMAP counts them; open3d
counts from pixel centres, so subtract 0.5 from cx, cy there), and ``scout.render.backproject`` of a depth
map lands on the mesh surface. One sample per pixel (see scout.render.gl), so RGB edges are not antialiased.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyrender
import trimesh

from scout.errors import InvalidInputError
from scout.render.camera import Camera, ViewSpec, bounding_sphere, opencv_to_opengl, orbit_camera
from scout.render.gl import GL_LOCK, shared_gl
from scout.render.lighting import LightRig, check_lighting
from scout.render.scene_mesh import scene_mesh

RENDERER_VERSION = "pyrender-egl-1"
BACKGROUND_RGB = (255, 255, 255)


def renderer_config(width: int, height: int, fov_y_deg: float = 40.0) -> str:
    """The renderer's configuration string (part of every view_id), e.g. ``pyrender-egl-1/512x512/fov40``."""
    return f"{RENDERER_VERSION}/{int(width)}x{int(height)}/fov{float(fov_y_deg):g}"


@dataclass(frozen=True)
class RenderedView:
    """One rendered view: what was asked, the camera that took it, its images, and the camera distance."""

    spec: ViewSpec
    camera: Camera
    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    distance: float


class ObjectRenderer:
    """Renders views of one mesh; the scene is built once and reused (use as a context manager).

    One instance is for one thread at a time; instances in different threads share the process's GL
    context under a lock.
    """

    def __init__(self, mesh: trimesh.Trimesh, width: int = 512, height: int = 512, fov_y_deg: float = 40.0) -> None:
        if int(width) < 1 or int(height) < 1:
            raise InvalidInputError(f"image size {width}x{height} is not positive")
        if not 1.0 <= float(fov_y_deg) <= 170.0:
            raise InvalidInputError(f"fov_y_deg {fov_y_deg} is outside [1, 170] degrees")
        self.width, self.height, self.fov_y_deg = int(width), int(height), float(fov_y_deg)
        self.center, self.radius = bounding_sphere(mesh.vertices)
        self.config = renderer_config(self.width, self.height, self.fov_y_deg)
        self._scene = pyrender.Scene(bg_color=np.array(BACKGROUND_RGB + (255,), float) / 255.0,
                                     ambient_light=np.zeros(3))
        self._scene.add(scene_mesh(mesh), name="object")
        self._lens = pyrender.IntrinsicsCamera(fx=1.0, fy=1.0, cx=0.0, cy=0.0, znear=0.01, zfar=1.0)
        self._lens_node = self._scene.add(self._lens, name="camera")
        self._rigs: dict[str, LightRig] = {}
        self._rig: LightRig | None = None
        self._closed = False

    def __enter__(self) -> "ObjectRenderer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def camera_for(self, elevation: float, azimuth: float) -> Camera:
        """Orbit camera at (elevation, azimuth) degrees that frames the object's bounding sphere."""
        return orbit_camera(self.center, self.radius, elevation, azimuth, self.width, self.height, self.fov_y_deg)

    def render_view(self, spec: ViewSpec) -> RenderedView:
        """The view ``spec`` asks for, from the orbit camera at its elevation and azimuth."""
        camera = self.camera_for(spec.elevation, spec.azimuth)
        rgb, depth, mask = self.render_camera(camera, spec.lighting)
        distance = float(np.linalg.norm(camera.cam_to_world[:3, 3] - self.center))
        return RenderedView(spec, camera, rgb, depth, mask, distance)

    def render_camera(self, camera: Camera, lighting: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (H,W,3 uint8), depth (H,W float32 z-depth, 0 = background) and mask (depth > 0) seen by ``camera``."""
        rig = self._use_rig(check_lighting(lighting))
        rgb, depth = self._render(camera, rig.render_flags, rig)
        depth = np.ascontiguousarray(depth, dtype=np.float32)
        return np.ascontiguousarray(rgb), depth, depth > 0

    def render_depth(self, camera: Camera) -> np.ndarray:
        """Depth only (H,W float32 z-depth, 0 = background): the fast path for simulated depth sensors."""
        return np.ascontiguousarray(self._render(camera, pyrender.RenderFlags.DEPTH_ONLY), dtype=np.float32)

    def close(self) -> None:
        """Stop rendering this object; its GL buffers go when the process renders another object (or release_gl)."""
        self._closed = True

    def _use_rig(self, lighting: str) -> LightRig:
        """Swap the scene's light nodes to ``lighting``'s rig (built once per object)."""
        rig = self._rigs.get(lighting)
        if rig is None:
            rig = self._rigs[lighting] = LightRig(lighting, self.center, self.radius)
        if rig is not self._rig:
            for node in self._rig.nodes if self._rig else ():
                self._scene.remove_node(node)
            for node in rig.nodes:
                self._scene.add_node(node)
            self._scene.ambient_light = rig.ambient
            self._rig = rig
        return rig

    def _render(self, camera: Camera, flags: int, rig: LightRig | None = None):  # noqa: ANN202 (pyrender's tuple or array)
        """Point the scene camera like ``camera`` (OpenCV pose and K), aim the lights and render with ``flags``."""
        if self._closed:
            raise InvalidInputError("this ObjectRenderer is closed; make a new one to render again")
        K = np.asarray(camera.K, float)
        lens = self._lens
        lens.fx, lens.fy = K[0, 0], K[1, 1]
        lens.cx, lens.cy = K[0, 2], K[1, 2]  # pyrender's projection takes OpenCV's cx, cy as they are
        lens.znear, lens.zfar = camera.near, camera.far
        self._scene.set_pose(self._lens_node, opencv_to_opengl(camera.cam_to_world))
        if rig is not None:
            rig.aim(self._scene, camera)
        with GL_LOCK:
            gl = shared_gl(camera.width, camera.height)
            gl.viewport_width, gl.viewport_height = camera.width, camera.height
            return gl.render(self._scene, flags)
