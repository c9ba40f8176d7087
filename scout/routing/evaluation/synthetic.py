"""Synthetic routing data with the structure of the real matrices, for tests and benchmarks.

Rows are views of objects; features mix an object latent with a view latent. Raw scores are
distance-like (lower is better): a shared image difficulty, a per-model relative term that depends
on the features, a per-(category, model) offset and noise, so that relative performance is
learnable, difficulty shifts every viewpoint-dependent model together, and category smoothing helps.
View-invariant columns depend on the object only (repeated over its views). Views cycle through the
GSO elevations (35°–85°); ``elevation_effect`` > 0 makes the first model better from high elevations.
"""

from __future__ import annotations

import numpy as np

from scout.routing.base import VIEW_INVARIANT, VIEWPOINT_DEPENDENT
from scout.routing.evaluation.data import RoutingData

GSO_ELEVATIONS = (35.0, 45.0, 60.0, 75.0, 85.0)  # paper appendix: 5 elevations x 3 azimuths per object


def synthetic_scores(n_objects: int = 60, views: int = 10, n_categories: int = 6, d: int = 32,
                     n_dependent: int = 4, n_invariant: int = 1, noise: float = 0.01, seed: int = 0,
                     elevation_effect: float = 0.0) -> RoutingData:
    """A structured n_objects * views x (n_dependent + n_invariant) score matrix with d features."""
    rng = np.random.default_rng(seed)
    obj_index = np.repeat(np.arange(n_objects), views)
    obj_latent = rng.normal(size=(n_objects, d))
    X = obj_latent[obj_index] + 0.7 * rng.normal(size=(n_objects * views, d))
    scale = 1.0 / np.sqrt(d)
    difficulty = 0.3 + 0.08 * np.tanh(X @ rng.normal(size=d) * scale)
    relative = 0.04 * np.tanh(X @ rng.normal(size=(d, n_dependent)) * scale * 2)
    category = np.arange(n_objects) % n_categories
    offsets = rng.normal(scale=0.02, size=(n_categories, n_dependent))[category[obj_index]]
    dependent = difficulty[:, None] + relative + offsets + noise * rng.normal(size=relative.shape)
    elevations = np.asarray(GSO_ELEVATIONS)[np.tile(np.arange(views), n_objects) % len(GSO_ELEVATIONS)]
    if elevation_effect:
        dependent[:, 0] -= elevation_effect * (elevations >= 75)
    invariant = (0.26 + 0.03 * np.arange(n_invariant)[None, :]
                 + 0.03 * np.tanh(obj_latent @ rng.normal(size=(d, n_invariant)) * scale))[obj_index]
    S = np.maximum(np.hstack([dependent, invariant]), 1e-3)
    names = tuple(f"model{j}" for j in range(n_dependent)) + tuple(f"scanner{j}" for j in range(n_invariant))
    kinds = (VIEWPOINT_DEPENDENT,) * n_dependent + (VIEW_INVARIANT,) * n_invariant
    objects = np.array([f"obj{i:04d}" for i in obj_index], dtype=object)
    categories = np.array([f"cat{c}" for c in category[obj_index]], dtype=object)
    return RoutingData(X.astype(np.float32), S, objects, categories, kinds, names, higher_is_better=False,
                       elevations=elevations, metric="dcd")
