"""Rigid refinement by the point-to-point Directional Distance Metric (DDM_P2P, REFERENCE.md §6), on CPU.

As rsy6318/DDM: queries = target points + N(0, std²) noise (``up_ratio`` copies, fresh each iteration)
plus the moving source points; each cloud's directional distance field at a query is the inverse-
squared-distance weighted mean of (q − p_k) over its K nearest points (weights detached); per query
e_u = |u_src − u_tgt|, e_v = ‖v_src − v_tgt‖₁, robust weight ω = exp(−β e_u)·exp(−β e_v) (detached);
loss = Σ (e_u + e_v)·ω / |Q|. An se(3) twist starting at 0 is optimised with Adam and a cosine schedule.

numpy only, chosen over torch for speed: on these small arrays torch's autograd and Adam cost more per
iteration than the whole DDM computation, and importing torch costs each scoring worker seconds. The
gradient is written out (tests/test_register.py checks it against torch autograd of the reference loss).
K nearest neighbours come from point-cloud-utils (nanoflann), chosen over scipy's cKDTree for speed: the
same neighbours, 1.5x faster on these sizes (most of DDM's time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import point_cloud_utils as pcu
from scipy.linalg import expm

from scout.errors import InvalidInputError


def knn(points: np.ndarray, queries: np.ndarray, k: int) -> np.ndarray:
    """Indices (Q, k) of the ``k`` nearest ``points`` to each query (exact, nanoflann)."""
    return pcu.k_nearest_neighbors(queries, points, k)[1]


@dataclass(frozen=True)
class DdmSettings:
    """DDM_P2P loss and optimiser settings (defaults: the DDM rigid demo with SCOUT's lr and 100 iterations)."""

    iterations: int = 100
    lr: float = 2e-2
    lr_min: float = 2e-4
    k: int = 5
    up_ratio: int = 10
    std: float = 0.05
    beta: float = 10.0


def twist_generator(twist: np.ndarray) -> np.ndarray:
    """The 4x4 generator of the se(3) twist (ω, ρ): [[ω^, ρ], [0, 0]]."""
    w0, w1, w2 = twist[:3]
    return np.array([[0.0, -w2, w1, twist[3]], [w2, 0.0, -w0, twist[4]], [-w1, w0, 0.0, twist[5]],
                     [0.0, 0.0, 0.0, 0.0]])


def se3_exp(twist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of the se(3) twist via the matrix exponential of its generator (as DDM's LieAlgebra.se3.exp)."""
    exp = expm(twist_generator(twist))
    return exp[:3, :3], exp[:3, 3]


def se3_exp_backward(twist: np.ndarray, grad_rotation: np.ndarray, grad_translation: np.ndarray) -> np.ndarray:
    """∂L/∂twist from ∂L/∂R and ∂L/∂t, through the matrix exponential.

    The adjoint of the exponential's Fréchet derivative at A is the Fréchet derivative at Aᵀ, read off
    the upper-right block of exp([[Aᵀ, G], [0, Aᵀ]]) (what torch's matrix_exp backward computes).
    """
    generator_t = twist_generator(twist).T
    block = np.zeros((8, 8))
    block[:4, :4] = block[4:, 4:] = generator_t
    block[:3, 4:7] = grad_rotation
    block[:3, 7] = grad_translation
    g = expm(block)[:4, 4:]
    return np.array([g[2, 1] - g[1, 2], g[0, 2] - g[2, 0], g[1, 0] - g[0, 1], g[0, 3], g[1, 3], g[2, 3]])


def directional_field(queries: np.ndarray, neighbours: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v, w) at each query from its K neighbours (Q, K, 3): v = Σ w_k (q − p_k), w ∝ 1/(d_k² + 1e-8).

    As DDM_P2P.cal_udf_weights; the distance u = ‖v + 1e-10‖ is ``unsigned_distance`` of v.
    """
    direction = queries[:, None, :] - neighbours
    inverse = 1.0 / (np.einsum("qkc,qkc->qk", direction, direction) + 1e-8)
    weights = inverse / inverse.sum(axis=1, keepdims=True)
    return np.einsum("qk,qkc->qc", weights, direction), weights


def unsigned_distance(v: np.ndarray) -> np.ndarray:
    shifted = v + 1e-10
    return np.sqrt(np.einsum("qc,qc->q", shifted, shifted))


def ddm_loss_and_grad(v_src: np.ndarray, weights: np.ndarray, src_idx: np.ndarray, u_tgt: np.ndarray,
                      v_tgt: np.ndarray, beta: float, n_points: int) -> tuple[float, np.ndarray]:
    """DDM_P2P loss and its gradient with respect to the ``n_points`` moving source points (n, 3).

    ``v_src``/``weights``/``src_idx``: the source field at each query, its detached weights and the indices
    of the source points they weigh; u_src = ‖v_src + 1e-10‖ as the reference. ∂v/∂p_k = −w_k I.
    """
    u_src = unsigned_distance(v_src)
    e_u = np.abs(u_tgt - u_src)
    e_v = np.sum(np.abs(v_src - v_tgt), axis=1)
    omega = np.exp(-beta * e_u) * np.exp(-beta * e_v)
    scale = omega / len(v_src)
    grad_v = scale[:, None] * (np.sign(u_src - u_tgt)[:, None] * (v_src + 1e-10) / u_src[:, None]
                               + np.sign(v_src - v_tgt))
    grad_neighbours = -weights[:, :, None] * grad_v[:, None, :]
    flat = src_idx.ravel()  # scatter-add onto the source points (bincount: ~8x faster than np.add.at)
    grad = np.stack([np.bincount(flat, weights=grad_neighbours[:, :, c].ravel(), minlength=n_points)
                     for c in range(3)], axis=1)
    return float(np.sum((e_u + e_v) * omega) / len(v_src)), grad


class Adam:
    """torch.optim.Adam's update (defaults betas (0.9, 0.999), eps 1e-8, no weight decay) on one vector."""

    def __init__(self, size: int, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.betas, self.eps, self.step_count = betas, eps, 0
        self.exp_avg, self.exp_avg_sq = np.zeros(size), np.zeros(size)

    def step(self, param: np.ndarray, grad: np.ndarray, lr: float) -> np.ndarray:
        beta1, beta2 = self.betas
        self.step_count += 1
        self.exp_avg += (grad - self.exp_avg) * (1.0 - beta1)  # torch's lerp
        self.exp_avg_sq = self.exp_avg_sq * beta2 + (1.0 - beta2) * grad * grad
        denom = np.sqrt(self.exp_avg_sq) / np.sqrt(1.0 - beta2 ** self.step_count) + self.eps
        return param - (lr / (1.0 - beta1 ** self.step_count)) * self.exp_avg / denom


def cosine_lr(settings: DdmSettings, iteration: int) -> float:
    """CosineAnnealingLR(T_max=iterations, eta_min=lr_min) at ``iteration`` (closed form)."""
    cosine = 1.0 + np.cos(np.pi * iteration / settings.iterations)
    return float(settings.lr_min + (settings.lr - settings.lr_min) * cosine / 2.0)


@dataclass(frozen=True, eq=False)
class DdmTarget:
    """The pose-independent half of DDM for one target cloud: per iteration, the noisy queries and the target's
    field there (a function of (tgt, settings, seed) alone, so an object's reconstructions share it)."""

    points: np.ndarray     # (n, 3) target points
    noisy: np.ndarray      # (iterations, Q, 3) queries: target points + N(0, std^2), up_ratio copies each
    u_noisy: np.ndarray    # (iterations, Q) target's unsigned distance at the queries
    v_noisy: np.ndarray    # (iterations, Q, 3) target's directional field at the queries
    settings: DdmSettings
    seed: int


def prepare_ddm_target(tgt: np.ndarray, settings: DdmSettings = DdmSettings(), seed: int = 0) -> DdmTarget:
    """Draw every iteration's noisy queries (one call: the same stream as one draw per iteration) and the target
    field at them, for ``ddm_refine`` of any number of source clouds onto ``tgt``."""
    generator = np.random.default_rng(seed)
    tgt = np.asarray(tgt, dtype=np.float64)
    iterations = settings.iterations
    noise = generator.normal(0.0, settings.std, (iterations, len(tgt), settings.up_ratio, 3))
    noisy = (tgt[None, :, None, :] + noise).reshape(-1, 3)
    v_noisy, _ = directional_field(noisy, tgt[knn(tgt, noisy, settings.k)])
    return DdmTarget(tgt, noisy.reshape(iterations, -1, 3), unsigned_distance(v_noisy).reshape(iterations, -1),
                     v_noisy.reshape(iterations, -1, 3), settings, seed)


def ddm_refine(src: np.ndarray, tgt: np.ndarray | DdmTarget, settings: DdmSettings = DdmSettings(),
               seed: int = 0) -> np.ndarray:
    """4x4 rigid transform that moves ``src`` onto ``tgt`` by minimising DDM_P2P from the identity.

    ``tgt``: the target points, or ``prepare_ddm_target(points, settings, seed)`` to share its half of the work.
    Exact shortcuts (a rigid motion x → xR + t preserves distances):
    - the target field at the noisy queries does not depend on the pose: computed for every iteration at once;
    - the K nearest moving-source points of a query q are the original source's at the pulled-back query
      (q − t)Rᵀ, and the field there is the source-frame field times R;
    - the moving source points queried against themselves keep their neighbours and weights, and their field
      is the source-frame field times R: computed once.
    """
    if not isinstance(tgt, DdmTarget):
        tgt = prepare_ddm_target(tgt, settings, seed)
    elif tgt.settings != settings or tgt.seed != seed:
        raise InvalidInputError(f"DDM target was prepared for {tgt.settings} and seed {tgt.seed}, not {settings} and "
                                f"seed {seed}; prepare it again")
    src, points = np.asarray(src, dtype=np.float64), tgt.points
    k, n = settings.k, len(src)
    self_idx = knn(src, src, k)
    v_self, w_self = directional_field(src, src[self_idx])
    n_noisy = tgt.noisy.shape[1]  # the first n_noisy rows of weights and indices are refilled every iteration
    weights = np.concatenate([np.empty((n_noisy, k)), w_self])
    indices = np.concatenate([np.empty((n_noisy, k), dtype=self_idx.dtype), self_idx])
    twist, optimizer = np.zeros(6), Adam(6)
    for i in range(settings.iterations):
        rotation, translation = se3_exp(twist)
        moved = src @ rotation + translation  # row-vector convention of DDM's Reconstruction_point
        pulled = (tgt.noisy[i] - translation) @ rotation.T
        indices[:n_noisy] = knn(src, pulled, k)
        v_noisy_src, weights[:n_noisy] = directional_field(pulled, src[indices[:n_noisy]])
        v_moved_tgt, _ = directional_field(moved, points[knn(points, moved, k)])
        v_src = np.concatenate([v_noisy_src, v_self]) @ rotation
        _, grad_points = ddm_loss_and_grad(
            v_src, weights, indices, np.concatenate([tgt.u_noisy[i], unsigned_distance(v_moved_tgt)]),
            np.concatenate([tgt.v_noisy[i], v_moved_tgt]), settings.beta, n)
        grad = se3_exp_backward(twist, src.T @ grad_points, grad_points.sum(axis=0))
        twist = optimizer.step(twist, grad, cosine_lr(settings, i))
    rotation, translation = se3_exp(twist)
    transform = np.eye(4)
    transform[:3, :3] = rotation.T  # x' = x R + t in row form is R^T x + t in column form
    transform[:3, 3] = translation
    return transform
