"""Test plugins for tests/test_incremental.py (named as such): superquadric and cd_l2 at bumped versions. A module
of its own with light imports, because each isolated model process imports the factory's module to rebuild it."""

from __future__ import annotations

import dataclasses

from scout.metrics.chamfer import ChamferL2
from scout.reconstruct.superquadric import SuperquadricModel


class BumpedChamferL2(ChamferL2):
    implementation = "2"  # as if its code changed what it computes


def bumped_superquadric() -> list[SuperquadricModel]:
    """superquadric at a new version, same code."""
    model = SuperquadricModel()
    model.spec = dataclasses.replace(SuperquadricModel.spec, version=SuperquadricModel.spec.version + ".1")
    return [model]
