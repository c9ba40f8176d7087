"""scout's GL plumbing around pyrender: one offscreen EGL context per process, single-sample framebuffers,
scout's fragment shader, shadow maps of the light's own size.

pyrender hard-codes 4x MSAA, whose depth resolve keeps one off-centre sample per pixel (back-projected depth
then sits 0.1-1 mm off the surface at 128 px) and which doubles the cost on llvmpipe; its PBR fragment shader
and 36-tap shadow filter cost another 2-3x there. The subclasses below change exactly those parts.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pyrender
from OpenGL.GL import (GL_DEPTH_COMPONENT24, GL_RENDERBUFFER, GL_RGBA, glBindRenderbuffer, glRenderbufferStorage,
                       glViewport)
from pyrender.shader_program import ShaderProgramCache

_SHADER_DIR = Path(__file__).with_name("shaders")


class _ShaderCache(ShaderProgramCache):
    """pyrender's shader cache, taking scout's version of a shader where ``shaders/`` has one."""

    def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):  # noqa: ANN001
        ours = [str(_SHADER_DIR / name) if name and (_SHADER_DIR / name).is_file() else name
                for name in (vertex_shader, fragment_shader, geometry_shader)]
        return super().get_program(*ours, defines=defines)  # absolute paths win in pyrender's os.path.join


class _ScoutRenderer(pyrender.Renderer):
    """pyrender's renderer with one sample per pixel, scout's fragment shader and sized shadow maps."""

    def __init__(self, viewport_width: int, viewport_height: int) -> None:
        super().__init__(viewport_width, viewport_height)
        self._program_cache = _ShaderCache()

    def _configure_main_framebuffer(self) -> None:
        stale = self._main_fb is None or self._main_fb_dims != (self.viewport_width, self.viewport_height)
        super()._configure_main_framebuffer()
        if stale:  # pyrender hard-codes 4x MSAA: re-allocate those buffers single-sample (blits become copies)
            for buffer, fmt in ((self._main_cb_ms, GL_RGBA), (self._main_db_ms, GL_DEPTH_COMPONENT24)):
                glBindRenderbuffer(GL_RENDERBUFFER, buffer)
                glRenderbufferStorage(GL_RENDERBUFFER, fmt, self.viewport_width, self.viewport_height)

    def _configure_shadow_mapping_viewport(self, light, flags) -> None:  # noqa: ANN001
        super()._configure_shadow_mapping_viewport(light, flags)
        glViewport(0, 0, light.shadow_texture.width, light.shadow_texture.height)  # pyrender assumes 2048


class _OffscreenRenderer(pyrender.OffscreenRenderer):
    """pyrender's EGL offscreen renderer driving a _ScoutRenderer."""

    def _create(self) -> None:
        super()._create()
        self._renderer = _ScoutRenderer(self.viewport_width, self.viewport_height)  # pyrender's holds no GL state yet

    def delete(self) -> None:
        """pyrender's delete without its full ``gc.collect()`` (a quarter second once torch/open3d are loaded)."""
        if self._platform is not None:
            self._platform.make_current()
            self._renderer.delete()
            self._platform.delete_context()
            self._renderer = self._platform = None


# One GL context per process, shared by every ObjectRenderer: shaders compile once (~0.1-0.2 s each on
# llvmpipe), and pyrender frees the previous object's buffers when it first renders the next object's scene.
# Keyed by pid so a forked child makes its own and never touches (or frees) the one it inherited.
GL_LOCK = threading.Lock()
_GL_BY_PID: dict[int, _OffscreenRenderer] = {}


def shared_gl(width: int, height: int) -> _OffscreenRenderer:
    """This process's offscreen renderer, made on first use; call it (and render) only while holding GL_LOCK."""
    gl = _GL_BY_PID.get(os.getpid())
    if gl is None:
        gl = _GL_BY_PID[os.getpid()] = _OffscreenRenderer(width, height)
    return gl


def release_gl() -> None:
    """Free this process's GL context and all it holds; the next render makes a fresh one."""
    with GL_LOCK:
        gl = _GL_BY_PID.pop(os.getpid(), None)
        if gl is not None:
            gl.delete()
