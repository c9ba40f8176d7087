"""Register a reconstruction onto its ground truth: miniball normalization, global search, ICP, DDM.

The stored transform maps the unit-sphere-normalized reconstruction onto the unit-sphere-normalized
ground truth, so scoring can reuse it (``apply_registration``) without registering again.
Every stage's winner is chosen by symmetric Chamfer-L1 on the registration samples (never by ICP's
one-sided fitness), and the identity is always a candidate, so an aligned pair is never made worse.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from scout.errors import InvalidInputError
from scout.ids import stable_hash
from scout.metrics.chamfer import symmetric_chamfer_l1
from scout.metrics.sampling import sample_surface
from scout.register.ddm import DdmSettings, DdmTarget, ddm_refine, prepare_ddm_target
from scout.register.global_search import best_hypotheses
from scout.register.icp import icp, point_cloud
from scout.register.normalize import normalize_unit_sphere, similarity

if TYPE_CHECKING:
    import open3d as o3d


@dataclass(frozen=True)
class RegistrationConfig:
    """Every setting of the registration; ``version`` is derived from them, so a change is a new version."""

    n_samples: int = 2048                 # surface samples per mesh for ICP and the Chamfer selection
    n_coarse: int = 256                   # subsample scoring each of the 277 rotation hypotheses
    icp_points: int = 1024                # ICP runs on the first icp_points registration samples
    use_pca: bool = True                  # the 24 proper principal-axis alignments
    grid_subdivisions: int = 1            # icosphere(1): 42 view directions
    grid_inplane: int = 6                 # × 6 in-plane angles (+ identity) = 253 grid rotations
    top_k: int = 5                        # hypotheses refined by ICP (besides the identity)
    icp_schedule: tuple[tuple[float, int], ...] = ((0.3, 20), (0.1, 20), (0.04, 20))
    allow_scale: bool = False             # bounded similarity scale in the ICP stage (off: rigid only)
    scale_bounds: tuple[float, float] = (0.8, 1.25)
    skip_search_at_floor: bool = True     # approximate shortcut, see register_meshes
    # DDM as SCOUT (lr 2e-2, 100 iterations) but on 512 points with 1 noisy query per target point
    # instead of the demo's 10: ~0.2 s instead of 2.7 s on one core; against 1024 x 10 the chosen pose
    # moves by a median 0.3 deg (benchmarks/bench_scoring.py, 10 YCB pairs; 2 queries per point cost
    # 0.13 s more and moved it by 0.25). None turns DDM off.
    ddm: DdmSettings | None = field(default_factory=lambda: DdmSettings(up_ratio=1))
    ddm_points: int = 512                 # DDM runs on the first ddm_points registration samples
    implementation: str = "2"  # 2: DDM in numpy (was torch), the same loss, gradient and Adam steps

    def params(self) -> dict:
        """JSON-ready settings plus the fixed conventions, as stored in the registrations table."""
        params = asdict(self)
        params["normalization"] = "miniball unit sphere (referenced vertices)"
        params["selection"] = "symmetric Chamfer-L1 on registration samples"
        params["rotations"] = "proper only (det=+1)"
        return params

    @property
    def version(self) -> str:
        return f"{self.implementation}-{stable_hash(self.params(), length=8)}"

    @property
    def method(self) -> str:
        """Short name of the procedure, e.g. miniball+pca24+grid253+icp+ddm."""
        grid = 1 + self.grid_inplane * (10 * 4 ** self.grid_subdivisions + 2)  # identity + vertices × in-plane
        return "+".join(["miniball", *(["pca24"] if self.use_pca else []), f"grid{grid}", "icp",
                         *(["ddm"] if self.ddm is not None else []), *(["scale"] if self.allow_scale else [])])


@dataclass(frozen=True)
class Registration:
    """One registration result: ``transform`` maps normalized recon onto normalized gt (4x4, row-major)."""

    transform: np.ndarray
    method: str
    version: str
    params: dict
    chamfer_before: float
    chamfer_after: float
    seconds: float


def transform_points(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ transform[:3, :3].T + transform[:3, 3]


class _Laps:
    """Wall and CPU seconds per named stage, for the registration record and the benchmark breakdown."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self._last = (time.perf_counter(), time.process_time())

    def lap(self, stage: str) -> None:
        now = (time.perf_counter(), time.process_time())
        self.wall[stage] = self.wall.get(stage, 0.0) + now[0] - self._last[0]
        self.cpu[stage] = self.cpu.get(stage, 0.0) + now[1] - self._last[1]
        self._last = now


@dataclass(frozen=True, eq=False)
class RegistrationTarget:
    """What registration needs of a ground truth, prepared once per object and reused by its reconstructions.

    Exact: every field is a function of (gt, config, seed) alone, as register_meshes computed it each time.
    """

    mesh: trimesh.Trimesh              # unit-sphere-normalized ground truth
    center: np.ndarray
    radius: float
    samples: np.ndarray                # config.n_samples seeded surface samples of ``mesh``
    tree: cKDTree
    cloud: o3d.geometry.PointCloud     # the first config.icp_points samples, for ICP
    floor: float                       # Chamfer between two samplings of the ground truth
    ddm: DdmTarget | None              # DDM's pose-independent half on the first config.ddm_points samples
    config: RegistrationConfig
    seed: int


def prepare_target(gt: trimesh.Trimesh, config: RegistrationConfig = RegistrationConfig(),
                   seed: int = 0) -> RegistrationTarget:
    """Normalize and sample the ground truth for registering any number of reconstructions onto it."""
    gt_n, center, radius = normalize_unit_sphere(gt)
    dst = sample_surface(gt_n, config.n_samples, seed)
    tree = cKDTree(dst)
    floor = symmetric_chamfer_l1(sample_surface(gt_n, config.n_samples, seed + 1), dst, tree)
    ddm = None if config.ddm is None else prepare_ddm_target(dst[: config.ddm_points], config.ddm, seed)
    return RegistrationTarget(gt_n, center, radius, dst, tree, point_cloud(dst[: config.icp_points]), floor, ddm,
                              config, seed)


def register_meshes(recon: trimesh.Trimesh, gt: trimesh.Trimesh, config: RegistrationConfig = RegistrationConfig(),
                    seed: int = 0, target: RegistrationTarget | None = None) -> Registration:
    """Normalize both meshes, search rotations, refine with ICP then DDM, keeping each stage only if it helps.

    ``target``: ``prepare_target(gt, config, seed)``, to share the ground truth's work across reconstructions.
    """
    start, laps = time.perf_counter(), _Laps()
    if target is None:
        target = prepare_target(gt, config, seed)
    elif target.config != config or target.seed != seed:
        raise InvalidInputError(f"registration target was prepared for seed {target.seed} and registration "
                                f"{target.config.version}, not seed {seed} and {config.version}; prepare it again")
    laps.lap("target")
    recon_n, recon_center, recon_radius = normalize_unit_sphere(recon)
    laps.lap("normalize")
    src = sample_surface(recon_n, config.n_samples, seed)
    dst, dst_tree = target.samples, target.tree
    source = point_cloud(src[: config.icp_points])
    laps.lap("sample")

    def chamfer(transform: np.ndarray) -> float:
        return symmetric_chamfer_l1(transform_points(transform, src), dst, dst_tree)

    def refine(init: np.ndarray) -> np.ndarray:
        return icp(source, target.cloud, init, config.icp_schedule, config.allow_scale, config.scale_bounds)

    candidates = {"identity": np.eye(4), "icp_from_identity": refine(np.eye(4))}
    scores = {name: chamfer(t) for name, t in candidates.items()}
    laps.lap("icp")
    # Approximate shortcut: when ICP from the identity is already as close as two samplings of the
    # ground truth are to each other, no hypothesis can be told apart from it; skip the search.
    searched = not (config.skip_search_at_floor and scores["icp_from_identity"] <= target.floor)
    if searched:
        hypotheses = best_hypotheses(src, dst, config.n_coarse, config.top_k, config.use_pca,
                                     config.grid_subdivisions, config.grid_inplane)
        laps.lap("search")
        for rank, init in enumerate(hypotheses):
            candidates[f"hypothesis_{rank}"] = refine(init)
            scores[f"hypothesis_{rank}"] = chamfer(candidates[f"hypothesis_{rank}"])
        laps.lap("icp")
    chosen = min(scores, key=lambda name: (scores[name], name != "identity"))
    transform, best = candidates[chosen], scores[chosen]

    ddm_kept, ddm_chamfer = False, None
    if config.ddm is not None:
        moved = transform_points(transform, src[: config.ddm_points])
        refined = ddm_refine(moved, target.ddm, config.ddm, seed) @ transform
        ddm_chamfer = chamfer(refined)
        if ddm_chamfer <= best:  # never let DDM worsen the symmetric Chamfer
            transform, best, ddm_kept = refined, ddm_chamfer, True
        laps.lap("ddm")

    params = config.params()
    params["outcome"] = {
        "recon_center": recon_center.tolist(), "recon_radius": recon_radius,
        "gt_center": target.center.tolist(), "gt_radius": target.radius, "chosen": chosen,
        "searched": searched, "floor_chamfer": target.floor, "candidate_chamfer": scores,
        "ddm_kept": ddm_kept, "ddm_chamfer": ddm_chamfer, "seed": seed, "stage_seconds": laps.wall,
        "stage_cpu_seconds": laps.cpu,
    }
    return Registration(transform=transform, method=config.method, version=config.version, params=params,
                        chamfer_before=scores["identity"], chamfer_after=best,
                        seconds=time.perf_counter() - start)


def apply_registration(recon: trimesh.Trimesh, gt: trimesh.Trimesh,
                       registration: Registration) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """(registered normalized recon, normalized gt) from a stored registration, without registering again."""
    outcome = registration.params.get("outcome", {})
    return registered_recon(recon, registration), _normalized(gt, outcome.get("gt_center"), outcome.get("gt_radius"))


def registered_recon(recon: trimesh.Trimesh, registration: Registration) -> trimesh.Trimesh:
    """The normalized reconstruction moved onto the normalized ground truth by a stored registration."""
    outcome = registration.params.get("outcome", {})
    recon_n = _normalized(recon, outcome.get("recon_center"), outcome.get("recon_radius"))
    recon_n.apply_transform(np.asarray(registration.transform, dtype=np.float64).reshape(4, 4))
    return recon_n


def _normalized(mesh: trimesh.Trimesh, center: list | None, radius: float | None) -> trimesh.Trimesh:
    """Normalized copy, reusing the stored ball when the record has it (exact: the ball is deterministic)."""
    if center is None or radius is None:
        return normalize_unit_sphere(mesh)[0]
    out = mesh.copy()
    out.apply_transform(similarity(1.0 / radius, -np.asarray(center, dtype=np.float64) / radius))
    return out
