"""A test plugin (tests/test_faults.py registers it through the ``scout.metrics`` entry points): a Chamfer-L1 metric
that injects a fault on the cells a control file names, identified by the reconstruction's vertex and face counts.

The control file (``$SCOUT_TEST_FAULTS``) is JSON: ``{"raise": [[V, F], ...], "oom": [[V, F], ...]}``; "raise"
raises, "oom" allocates 128 MB blocks, pausing briefly between them so the Dask nanny's memory monitor sees them,
until the nanny kills the worker for its memory (capped at 3 GB: a worker without a memory limit fails with
MemoryError instead of taking the machine).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass

import numpy as np

from scout.metrics.chamfer import chamfer_l1
from scout.metrics.contract import Metric, ScoringPair

OOM_BLOCK_BYTES = 128 << 20
OOM_CAP_BYTES = 3 << 30


class InjectedFault(RuntimeError):
    """The fault this test plugin raises on purpose."""


def faults() -> dict[str, list[list[int]]]:
    path = os.environ.get("SCOUT_TEST_FAULTS", "")
    return json.loads(open(path).read() or "{}") if path and os.path.isfile(path) else {}


@dataclass(frozen=True)
class FaultInjectingChamfer(Metric):
    """CD-L1 on 1,000 samples, with the faults of the control file."""

    n_points: int = 1000
    name = "test_fault_cd"
    direction = "lower"
    opt_in = True  # never in another test's default metric list

    @property
    def params(self) -> dict:
        return {"n_points": self.n_points, "purpose": "test plugin: injects faults"}

    @property
    def worst_value(self) -> float:
        return 2.0

    def compute(self, pair: ScoringPair) -> float:
        recon = pair.mesh("recon")
        cell = [len(recon.vertices), len(recon.faces)]
        control = faults()
        if cell in control.get("raise", []):
            raise InjectedFault(f"injected fault on the reconstruction with {cell[0]} vertices, {cell[1]} faces")
        if cell in control.get("oom", []):
            hog = []
            while len(hog) * OOM_BLOCK_BYTES < OOM_CAP_BYTES:
                hog.append(np.ones(OOM_BLOCK_BYTES, np.uint8))
                time.sleep(0.05)
            raise MemoryError("the fault plugin's allocation reached its cap without being killed")
        return chamfer_l1(pair.nearest("recon", self.n_points)[0], pair.nearest("gt", self.n_points)[0])
