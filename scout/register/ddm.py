"""Rigid refinement by the point-to-point Directional Distance Metric (DDM_P2P, REFERENCE.md §6), on CPU.

As rsy6318/DDM: queries = target points + N(0, std²) noise (``up_ratio`` copies, fresh each iteration)
plus the moving source points; each cloud's directional distance field at a query is the inverse-
squared-distance weighted mean of (q − p_k) over its K nearest points (weights detached); per query
e_u = |u_src − u_tgt|, e_v = ‖v_src − v_tgt‖₁, robust weight ω = exp(−β e_u)·exp(−β e_v) (detached);
loss = Σ (e_u + e_v)·ω / |Q|. An se(3) twist starting at 0 is optimised with Adam and a cosine schedule.
K-NN indices come from scipy cKDTree each iteration; the gradient flows through the gathered source points
(hand-written) and on through the se(3) exponential (torch autograd), stepped by torch's Adam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree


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


def se3_exp(twist: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(R, t) of the se(3) twist (ω, ρ) via the matrix exponential of its 4x4 generator."""
    w, rho = twist[:3], twist[3:]
    zero = torch.zeros((), dtype=twist.dtype)
    generator = torch.stack([
        torch.stack([zero, -w[2], w[1], rho[0]]),
        torch.stack([w[2], zero, -w[0], rho[1]]),
        torch.stack([-w[1], w[0], zero, rho[2]]),
        torch.zeros(4, dtype=twist.dtype),
    ])
    exp = torch.linalg.matrix_exp(generator)
    return exp[:3, :3], exp[:3, 3]


def directional_field(queries: np.ndarray, neighbours: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, w) at each query from its K neighbours (Q, K, 3).

    v = Σ w_k (q − p_k) with w ∝ 1/(d_k² + 1e-8), and u = ‖v + 1e-10‖, as DDM_P2P.cal_udf_weights.
    """
    direction = queries[:, None, :] - neighbours
    inverse = 1.0 / (np.einsum("qkc,qkc->qk", direction, direction) + 1e-8)
    weights = inverse / inverse.sum(axis=1, keepdims=True)
    v = np.einsum("qk,qkc->qc", weights, direction)
    shifted = v + 1e-10
    return np.sqrt(np.einsum("qc,qc->q", shifted, shifted)), v, weights


def ddm_loss_and_grad(queries: np.ndarray, moved: np.ndarray, src_idx: np.ndarray, u_tgt: np.ndarray,
                      v_tgt: np.ndarray, beta: float) -> tuple[float, np.ndarray]:
    """DDM_P2P loss and its gradient with respect to the moving source points (n, 3).

    Hand-written backward for speed (torch autograd on these small tensors cost ~7 ms of a ~12 ms
    iteration); it is the gradient autograd gives for the reference code, weights and ω detached, as
    tests/test_register.py checks against torch.
    """
    u_src, v_src, weights = directional_field(queries, moved[src_idx])
    e_u = np.abs(u_tgt - u_src)
    e_v = np.sum(np.abs(v_src - v_tgt), axis=1)
    omega = np.exp(-beta * e_u) * np.exp(-beta * e_v)
    scale = omega / len(queries)
    grad_v = scale[:, None] * (np.sign(u_src - u_tgt)[:, None] * (v_src + 1e-10) / u_src[:, None]
                               + np.sign(v_src - v_tgt))
    grad_neighbours = -weights[:, :, None] * grad_v[:, None, :]  # ∂v/∂p_k = −w_k I
    flat = src_idx.ravel()  # scatter-add onto the source points (bincount: ~8x faster than np.add.at)
    grad = np.stack([np.bincount(flat, weights=grad_neighbours[:, :, c].ravel(), minlength=len(moved))
                     for c in range(3)], axis=1)
    return float(np.sum((e_u + e_v) * omega) / len(queries)), grad


def ddm_refine(src: np.ndarray, tgt: np.ndarray, settings: DdmSettings = DdmSettings(), seed: int = 0) -> np.ndarray:
    """4x4 rigid transform that moves ``src`` onto ``tgt`` by minimising DDM_P2P from the identity."""
    generator = np.random.default_rng(seed)
    src, tgt = np.asarray(src, dtype=np.float64), np.asarray(tgt, dtype=np.float64)
    x = torch.from_numpy(src)
    tgt_tree = cKDTree(tgt)
    # Exact shortcut: a rigid motion preserves distances, so the K nearest moving-source points of a
    # query q are those of the original source at the pulled-back query (q − t)Rᵀ: one tree, built once.
    # The source points queried against themselves are fixed under that pull-back, so their indices are too.
    src_tree = cKDTree(src)
    _, self_idx = src_tree.query(src, k=settings.k)
    twist = torch.zeros(6, dtype=torch.float64, requires_grad=True)
    optimizer = torch.optim.Adam([twist], lr=settings.lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=settings.iterations, eta_min=settings.lr_min)
    for _ in range(settings.iterations):
        rotation, translation = se3_exp(twist)
        moved = x @ rotation + translation  # row-vector convention of DDM's Reconstruction_point
        moved_np = moved.detach().numpy()
        r_np, t_np = rotation.detach().numpy(), translation.detach().numpy()
        noisy = (tgt[:, None, :] + generator.normal(0.0, settings.std, (len(tgt), settings.up_ratio, 3))).reshape(-1, 3)
        queries = np.concatenate([noisy, moved_np])
        _, tgt_idx = tgt_tree.query(queries, k=settings.k)
        u_tgt, v_tgt, _ = directional_field(queries, tgt[tgt_idx])
        _, noisy_src_idx = src_tree.query((noisy - t_np) @ r_np.T, k=settings.k)
        src_idx = np.concatenate([noisy_src_idx, self_idx])
        _, grad = ddm_loss_and_grad(queries, moved_np, src_idx, u_tgt, v_tgt, settings.beta)
        optimizer.zero_grad()
        moved.backward(torch.from_numpy(grad))  # autograd carries ∂L/∂points through the se(3) exponential
        optimizer.step()
        schedule.step()
    rotation, translation = se3_exp(twist.detach())
    transform = np.eye(4)
    transform[:3, :3] = rotation.numpy().T  # x' = x R + t in row form is R^T x + t in column form
    transform[:3, 3] = translation.numpy()
    return transform
