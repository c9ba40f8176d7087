"""RouterDC baseline (Chen et al. 2024; REFERENCE.md §9b ``routerdc_script.py``), C0 costs only.

Backbone MLP d->128->128->128 (ReLU, dropout 0.2) and one learned embedding per viewpoint-dependent
model (init N(0, 0.78)); logits = cosine(backbone(x), embedding) / T with T = 0.1. Training targets
are scores exp(u / 0.1). Loss = sample-LLM contrastive loss (top_k = 2 positives, last_k = 1
negative) + 1.0 x cluster contrastive loss (KMeans(5, random_state = seed, n_init = 10) on the
training features, sklearn's algorithm as learners/kmeans.py runs it; one same-cluster positive and H = 3
other-cluster negatives per sample, cosine similarities without temperature). AdamW(1e-4, wd 1e-4),
1000 steps of batch 128.

Quirks of the reference kept on purpose: a positive whose score is <= 0 is masked; a negative
whose score is > 0.5 is excluded (-inf), which with exp(-DCD / 0.1) drops negatives with DCD < 0.069;
the data loader is rebuilt each pass with the same seeded generator, so every pass repeats one
order (``reshuffle_each_pass=True`` draws a new order instead). The cluster loss samples its
positives and negatives with a generator seeded from the fit seed; the reference draws them from
torch's global RNG, so the draws (not their distribution) differ. The router ranks the
viewpoint-dependent models only: view-invariant columns get utility -inf and must cost +inf.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from scout.routing.base import VIEW_INVARIANT, FitData, Router, UnsupportedCostError
from scout.routing.learners.kmeans import kmeans_labels
from scout.routing.learners.networks import FUSED, load_module_arrays, mlp, module_arrays, net_seed, seeded_torch
from scout.routing.settings import bool_setting, float_setting, int_setting


def cosine_matrix(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise cosine similarity (rows of a against rows of b), as compute_similarity('cos')."""
    return (a @ b.T) / (a.norm(dim=1).unsqueeze(1) * b.norm(dim=1).unsqueeze(0))


class DualContrastiveNet(nn.Module):
    """Backbone plus model embeddings; forward gives (cosine / T logits, hidden state)."""

    def __init__(self, d_in: int, n_models: int, hidden: int, state_dim: int, dropout: float, std: float) -> None:
        super().__init__()
        self.backbone = mlp(d_in, state_dim, hidden, dropout)
        self.embeddings = nn.Embedding(n_models, state_dim)
        with torch.no_grad():
            nn.init.normal_(self.embeddings.weight, mean=0.0, std=std)

    def forward(self, x: torch.Tensor, T: float) -> tuple[torch.Tensor, torch.Tensor]:
        hidden = self.backbone(x)
        return cosine_matrix(hidden, self.embeddings.weight) / T, hidden


def sample_llm_loss(logits: torch.Tensor, scores: torch.Tensor, top_k: int, last_k: int) -> torch.Tensor:
    """Sum over the top_k models of -log softmax([positive, last_k negatives])[positive], batch-averaged."""
    top_scores, top_index = scores.sort(dim=-1, descending=True)
    last_scores, negative_index = scores.topk(k=last_k, largest=False, dim=-1)
    negatives = torch.gather(logits, 1, negative_index)
    negatives = torch.where(last_scores > 0.5, torch.full_like(negatives, float("-inf")), negatives)
    loss = logits.new_zeros(())
    for i in range(top_k):
        positive = torch.gather(logits, 1, top_index[:, i:i + 1])
        mask = (top_scores[:, i] > 0).to(logits.dtype)
        log_p = torch.log_softmax(torch.cat([positive, negatives], dim=-1), dim=-1)[:, 0]
        loss = loss + torch.mean(-log_p * mask)
    return loss


def cluster_loss(hidden: torch.Tensor, cluster_ids: torch.Tensor, H: int, generator: torch.Generator) -> torch.Tensor:
    """Per sample: one random same-cluster positive (itself possible) vs H random other-cluster negatives.

    Vectorised: uniform random keys masked to the allowed set, argmax (positive) and top-H (negatives)
    pick uniformly without replacement. Samples with fewer than H negatives are skipped, as in the reference.
    """
    sim = cosine_matrix(hidden, hidden)
    same = cluster_ids[:, None] == cluster_ids[None, :]
    keys = torch.rand(sim.shape, generator=generator)
    positive = torch.where(same, keys, torch.full_like(keys, -1.0)).argmax(dim=1, keepdim=True)
    valid = (~same).sum(dim=1) >= H
    if not bool(valid.any()):
        return sim.new_zeros(())
    negative = torch.where(~same, keys, torch.full_like(keys, -1.0)).topk(H, dim=1).indices
    chosen = torch.gather(sim, 1, torch.cat([positive, negative], dim=1))[valid]
    return torch.mean(-torch.log_softmax(chosen, dim=-1)[:, 0])


class RouterDCRouter(Router):
    """Dual-contrastive router; ranks viewpoint-dependent models by softmax of its logits."""

    name = "routerdc"
    version = "1"
    cost_aware = False
    couples_view_invariant = True  # it has no way to score a view-invariant method: those are -inf
    settings = (
        float_setting("T", 0.1, "temperature of the cosine logits", low=0, low_open=True),
        float_setting("score_temperature", 0.1, "training targets are exp(u / score_temperature)", low=0,
                      low_open=True),
        float_setting("lr", 1e-4, "AdamW learning rate", low=0, low_open=True),
        float_setting("weight_decay", 1e-4, "AdamW weight decay", low=0),
        int_setting("steps", 1000, "optimiser steps", low=1),
        int_setting("batch_size", 128, "mini-batch size", low=1),
        int_setting("top_k", 2, "positives of the sample-LLM loss", low=1),
        int_setting("last_k", 1, "negatives of the sample-LLM loss", low=1),
        int_setting("H", 3, "other-cluster negatives of the cluster loss", low=1),
        float_setting("cluster_loss_weight", 1.0, "weight of the cluster contrastive loss", low=0),
        int_setting("n_clusters", 5, "KMeans clusters of the training features", low=1),
        int_setting("hidden", 128, "backbone hidden units", low=1),
        int_setting("state_dim", 128, "backbone output and model-embedding dimension", low=1),
        float_setting("dropout", 0.2, "dropout probability", low=0, high=1, high_open=True),
        float_setting("embedding_std", 0.78, "std of the model embeddings' initialisation", low=0, low_open=True),
        int_setting("init_seed", None, "fixed network seed (none: the fit seed)", low=0, optional=True),
        bool_setting("reshuffle_each_pass", False, "draw a new batch order each pass (the reference repeats one)"),
    )

    def check_supported_costs(self, costs: np.ndarray) -> None:
        super().check_supported_costs(costs)
        inv = [c.name for j, c in enumerate(self.columns) if c.kind == VIEW_INVARIANT and costs[j] != np.inf]
        if inv:
            raise UnsupportedCostError(f"routerdc cannot score view-invariant methods {inv}; give them cost +inf")

    def _new_net(self, d_in: int) -> DualContrastiveNet:
        p = self.params
        return DualContrastiveNet(d_in, len(self._dep), int(p["hidden"]), int(p["state_dim"]), float(p["dropout"]),
                                  float(p["embedding_std"]))

    def _fit_learned(self, data: FitData) -> None:
        p = self.params
        self._dep = [j for j, kind in enumerate(data.kinds) if kind != VIEW_INVARIANT]
        self._k = len(data.kinds)
        seed = net_seed(p, data.seed)
        scores = torch.from_numpy(np.exp(data.U[:, self._dep] / float(p["score_temperature"])).astype(np.float32))
        clusters = torch.from_numpy(kmeans_labels(data.X, int(p["n_clusters"]), data.seed, n_init=10))
        X = torch.from_numpy(data.X)
        n, batch, steps = X.shape[0], int(p["batch_size"]), int(p["steps"])
        with seeded_torch(seed):
            self._net = self._new_net(data.X.shape[1])
            optimizer = torch.optim.AdamW(self._net.parameters(), lr=float(p["lr"]), weight_decay=float(p["weight_decay"]),
                                          **FUSED)
            pair_rng = torch.Generator().manual_seed(seed + 1)
            shuffle_rng = torch.Generator().manual_seed(seed)
            self._net.train()
            step = 0
            while step < steps:
                if not p["reshuffle_each_pass"]:
                    shuffle_rng = torch.Generator().manual_seed(seed)
                order = torch.randperm(n, generator=shuffle_rng)
                for start in range(0, n, batch):
                    idx = order[start:start + batch]
                    logits, hidden = self._net(X.index_select(0, idx), float(p["T"]))
                    loss = sample_llm_loss(logits, scores.index_select(0, idx), int(p["top_k"]), int(p["last_k"]))
                    if float(p["cluster_loss_weight"]):
                        loss = loss + float(p["cluster_loss_weight"]) * cluster_loss(
                            hidden, clusters.index_select(0, idx), int(p["H"]), pair_rng)
                    optimizer.zero_grad()
                    loss.backward()
                    optimizer.step()
                    step += 1
                    if step >= steps:
                        break
        self._net.eval()

    @torch.inference_mode()
    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        """log softmax of the logits for the viewpoint-dependent models (a ranking, not a utility); -inf elsewhere."""
        logits, _ = self._net(torch.from_numpy(X), float(self.params["T"]))
        out = np.full((X.shape[0], self._k), -np.inf)
        out[:, self._dep] = torch.log_softmax(logits, dim=1).double().numpy()
        return out

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"dep": self._dep, "k": self._k}, module_arrays(self._net)

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._dep, self._k = [int(j) for j in params["dep"]], int(params["k"])
        self._net = load_module_arrays(self._new_net(int(self.n_features)), arrays)
