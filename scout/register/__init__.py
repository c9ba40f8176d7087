"""Registration of reconstructions onto ground truth: unit-sphere normalization, global search, ICP, DDM."""

from scout.register.normalize import normalize_unit_sphere
from scout.register.pipeline import Registration, RegistrationConfig, apply_registration, register_meshes

__all__ = ["Registration", "RegistrationConfig", "apply_registration", "normalize_unit_sphere", "register_meshes"]
