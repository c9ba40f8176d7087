"""Contact sheet of textured meshes (pyrender offscreen), for people to look at a generated set."""

from __future__ import annotations

import numpy as np
import trimesh
from PIL import Image, ImageDraw, ImageFont

from scout.render.camera import opencv_to_opengl, orbit_camera
from scout.render.gl import GL_LOCK, shared_gl  # importing scout.render selects EGL before OpenGL loads


def render_tile(mesh: trimesh.Trimesh, size: int = 256, elevation: float = 30.0, azimuth: float = 35.0) -> np.ndarray:
    """One RGB view of ``mesh`` from an orbit camera framing its bounding sphere, lit by a head light."""
    import pyrender

    centre = mesh.bounds.mean(axis=0)
    radius = float(np.linalg.norm(mesh.vertices - centre, axis=1).max())
    camera = orbit_camera(centre, radius, elevation, azimuth, size, size, margin=1.05)
    scene = pyrender.Scene(bg_color=[0.93, 0.93, 0.93, 1.0], ambient_light=[0.35, 0.35, 0.35])
    scene.add(pyrender.Mesh.from_trimesh(mesh, smooth=False))
    K = camera.K
    pose = opencv_to_opengl(camera.cam_to_world)
    scene.add(pyrender.IntrinsicsCamera(K[0, 0], K[1, 1], K[0, 2], K[1, 2], camera.near, camera.far * 2), pose=pose)
    scene.add(pyrender.DirectionalLight(intensity=3.0), pose=pose)
    # the process's shared context, not a renderer of its own: pyrender's delete() terminates the EGL display,
    # which every context of the process shares, so the next ObjectRenderer render failed (EGL_BAD_DISPLAY)
    with GL_LOCK:
        gl = shared_gl(size, size)
        gl.viewport_width, gl.viewport_height = size, size
        color, _ = gl.render(scene)
    return color


def preview_sheet(meshes: list[tuple[str, trimesh.Trimesh]], tile: int = 256, columns: int = 6) -> np.ndarray:
    """Grid of labelled renders of (label, mesh) pairs, as an RGB uint8 array."""
    rows = -(-len(meshes) // columns)
    sheet = Image.new("RGB", (columns * tile, rows * tile), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default(size=max(10, tile // 16))
    for i, (label, mesh) in enumerate(meshes):
        x, y = (i % columns) * tile, (i // columns) * tile
        sheet.paste(Image.fromarray(render_tile(mesh, tile)), (x, y))
        draw.text((x + 4, y + 2), label, font=font, fill=(20, 20, 20))
    return np.asarray(sheet)
