"""Matrix-factorisation baseline after RouteLLM (REFERENCE.md §9b ``BilinearRouter``, ``train_router``).

s(x, m) = w . ((P x) * e_m) + b with P: d -> 32 (no bias), e_m = Embedding(k1, 32) (not normalised)
and a final Linear(32, 1) with bias, trained by MSE on every (image, model) pair of raw scores with
AdamW(5e-4, wd 1e-4), batch 128, 10 epochs. Pairs are indexed rather than materialised: pair p is
image p // k1 and model p % k1, the order of np.repeat(X, k1) with np.tile(arange(k1), n).

The score is evaluated as x . v_m + b with v_m = P^T (w * e_m): the same function and parameters,
with d multiply-adds per pair instead of 32 d (the projection P x of every pair dominated training),
as one GEMM of the batch's images against the k1 directions.
Autograd gives the same gradients up to float32 summation order, so trained weights differ from the
P x form only by rounding (REFERENCE.md §9b settings unchanged; regret change measured in
benchmarks/bench_evaluate.py --protocol).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from scout.routing.base import FitData, Router
from scout.routing.learners.networks import FUSED, load_module_arrays, module_arrays, net_seed, seeded_torch
from scout.routing.settings import int_setting, network_settings


class BilinearScorer(nn.Module):
    """Score of each (image feature, model id) pair; layers built in the reference order (same init)."""

    def __init__(self, d_in: int, n_models: int, embed_dim: int) -> None:
        super().__init__()
        self.prompt_proj = nn.Linear(d_in, embed_dim, bias=False)
        self.model_embeddings = nn.Embedding(n_models, embed_dim)
        self.linear = nn.Linear(embed_dim, 1)

    def directions(self) -> torch.Tensor:
        """k1 x d: v_m = P^T (w * e_m), so that s(x, m) = x . v_m + b."""
        return (self.model_embeddings.weight * self.linear.weight) @ self.prompt_proj.weight

    def forward(self, x: torch.Tensor, model_ids: torch.Tensor) -> torch.Tensor:
        return self.all_models(x).gather(1, model_ids.unsqueeze(1)).squeeze(1)

    def all_models(self, x: torch.Tensor) -> torch.Tensor:
        """n x k1 scores of every model for each image (one small GEMM)."""
        return x @ self.directions().T + self.linear.bias


class MatrixFactorizationRouter(Router):
    """Bilinear (image, model) score regression; utilities by direction."""

    name = "mf"
    version = "1"
    settings = network_settings(lr=5e-4, epochs=10, dropout=False) + (
        int_setting("embed_dim", 32, "dimension of the image projection and model embeddings", low=1),)

    def _fit_learned(self, data: FitData) -> None:
        n, m = data.S.shape
        self._m, self._sign = m, data.sign
        seed = net_seed(self.params, data.seed)
        X = torch.from_numpy(data.X)
        targets = torch.from_numpy(np.ascontiguousarray(data.S.reshape(-1), dtype=np.float32))
        batch = int(self.params["batch_size"])
        with seeded_torch(seed):
            self._net = BilinearScorer(data.X.shape[1], m, int(self.params["embed_dim"]))
            optimizer = torch.optim.AdamW(self._net.parameters(), lr=float(self.params["lr"]),
                                          weight_decay=float(self.params["weight_decay"]), **FUSED)
            generator = torch.Generator().manual_seed(seed)
            self._net.train()
            for _ in range(int(self.params["epochs"])):
                order = torch.randperm(n * m, generator=generator)
                for start in range(0, n * m, batch):
                    pairs = order[start:start + batch]
                    loss = nn.functional.mse_loss(self._net(X.index_select(0, pairs // m), pairs % m), targets[pairs])
                    optimizer.zero_grad()
                    loss.backward()
                    optimizer.step()
        self._net.eval()

    @torch.inference_mode()
    def _predict_learned(self, X: np.ndarray) -> np.ndarray:
        return self._sign * self._net.all_models(torch.from_numpy(X)).double().numpy()

    def _learned_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"m": self._m, "sign": self._sign}, module_arrays(self._net)

    def _restore_learned(self, params: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self._m, self._sign = int(params["m"]), float(params["sign"])
        net = BilinearScorer(int(self.n_features), self._m, int(self.params["embed_dim"]))
        self._net = load_module_arrays(net, arrays)
