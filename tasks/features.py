"""Extract image features for a batch of views (one extractor instance per batch)."""

from __future__ import annotations

from schemas.rows import FeatureRow
from scout.features.registry import get_extractor
from tasks.memory import worker_task
from tasks.views import load_view_input


def extract_features_of_views(views: list[dict], extractor_name: str) -> list[dict]:
    """``views``: views rows (URIs, K, cam_to_world, elevation); returns feature rows, each recording the inputs
    the extractor read (what a router trained on them needs at routing time)."""
    extractor = get_extractor(extractor_name)
    rows = []
    for view in views:
        data = load_view_input(view)
        given = {"mask": data.mask, "depth": data.depth, "camera_elevation": view["elevation"]}
        vector = extractor.extract(data.rgb, **given)
        rows.append(FeatureRow(view_id=view["view_id"], extractor=extractor.name,
                               extractor_version=extractor.version, dim=int(vector.shape[0]),
                               vector=vector.astype(float).tolist(), inputs=extractor.consumed(data.rgb, **given),
                               ).to_row())
    return rows


extract_view_features = worker_task("extract-features")(extract_features_of_views)
