"""Rendering: camera protocols, lighting rigs (flash, surround), the pyrender backend, contact sheets.

pyrender renders offscreen through EGL (Mesa's llvmpipe on the CPU, the GPU where there is one); the
platform must be chosen before anything imports OpenGL, so it is set here, where every import of
``scout.render.*`` (and so every Dask worker that renders) passes first.
"""

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
