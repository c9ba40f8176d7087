"""Lighting rigs: ``flash`` (one light by the lens, strong shading and thin shadows) and ``surround``
(several lights around and above the object, a flat look that the paper notes is harder for image-to-3D).

A rig owns pyrender light nodes for one object; the renderer swaps whole rigs in and out of its scene and
calls ``aim`` before every view so camera-attached lights follow the camera. Intensities are set so a
white Lambertian surface facing a light reaches the gain below in linear radiance, whatever the object's
size: pyrender's diffuse term is albedo / pi times the light's radiance (point/spot: intensity / d^2).
"""

from __future__ import annotations

import math

import numpy as np
import pyrender

from scout.errors import InvalidInputError
from scout.render.camera import Camera, look_at, opencv_to_opengl

LIGHTINGS = ("flash", "surround")

# flash: a spot light mounted above the lens (hot-shoe offset as a fraction of the camera distance), so
# its shadows fall just below edges (geometric cues); 1/d^2 fall-off over the object gives strong shading.
FLASH_OFFSET = 0.25
FLASH_GAIN = 0.55
FLASH_AMBIENT = 0.03
FLASH_SHADOW_SIZE = 1024  # shadow-map texels per side (pyrender's default 2048 costs ~20 ms a frame on llvmpipe)
# surround: world-fixed directional lights, (elevation, azimuth) in degrees, plus a strong ambient term.
# At most 4: pyrender binds 4 lights of a kind (and scout's shader loops over 4).
SURROUND_DIRECTIONS = ((20.0, 0.0), (20.0, 120.0), (20.0, 240.0), (90.0, 0.0))
SURROUND_GAIN = 0.4
SURROUND_AMBIENT = 0.3


def check_lighting(lighting: str) -> str:
    """Return ``lighting`` if it names a rig, else raise InvalidInputError."""
    if lighting not in LIGHTINGS:
        raise InvalidInputError(f"unknown lighting {lighting!r}; use one of {list(LIGHTINGS)}")
    return lighting


def _direction(elevation: float, azimuth: float) -> np.ndarray:
    el, az = math.radians(elevation), math.radians(azimuth)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def _light_pose(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """OpenGL pose of a light at ``position`` shining at ``target`` (pyrender lights shine along -z)."""
    return opencv_to_opengl(look_at(position, target))


class LightRig:
    """The light nodes of one lighting style around one object (centre and bounding-sphere radius)."""

    def __init__(self, lighting: str, center: np.ndarray, radius: float) -> None:
        self.lighting = check_lighting(lighting)
        self.center = np.asarray(center, float)
        self.radius = float(radius)
        if lighting == "flash":
            spot = pyrender.SpotLight(color=np.ones(3), intensity=1.0, innerConeAngle=0.3, outerConeAngle=0.4)
            spot._generate_shadow_texture(size=FLASH_SHADOW_SIZE)  # before pyrender makes its 2048-texel one
            self.nodes = (pyrender.Node(name="flash", light=spot),)
            self.ambient = np.full(3, FLASH_AMBIENT)
            self.render_flags = pyrender.RenderFlags.SHADOWS_SPOT
        else:
            intensity = SURROUND_GAIN * math.pi
            self.nodes = tuple(
                pyrender.Node(name=f"surround{i}", light=pyrender.DirectionalLight(color=np.ones(3), intensity=intensity),
                              matrix=_light_pose(self.center + _direction(el, az), self.center))
                for i, (el, az) in enumerate(SURROUND_DIRECTIONS))
            self.ambient = np.full(3, SURROUND_AMBIENT)
            self.render_flags = pyrender.RenderFlags.NONE

    def aim(self, scene: pyrender.Scene, camera: Camera) -> None:
        """Move camera-attached lights (the flash) for a view from ``camera``; world-fixed lights stay."""
        if self.lighting != "flash":
            return
        eye = camera.cam_to_world[:3, 3]
        image_up = -camera.cam_to_world[:3, 1]
        position = eye + FLASH_OFFSET * np.linalg.norm(eye - self.center) * image_up
        reach = float(np.linalg.norm(position - self.center))
        # cone: full strength over the bounding sphere, fading out just beyond it
        inner = math.asin(min(1.1 * self.radius / reach, 0.95)) if reach > 0 else 1.2
        spot = self.nodes[0].light
        spot.outerConeAngle = min(inner + 0.15, math.pi / 2)  # outer first: pyrender checks inner <= outer
        spot.innerConeAngle = inner
        spot.intensity = FLASH_GAIN * math.pi * reach ** 2
        scene.set_pose(self.nodes[0], _light_pose(position, self.center))
