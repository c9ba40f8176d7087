"""The model pool as the warehouse keeps it: the recipes `scout models add` registered (path + content hash, at
their current version) and the models `scout models remove` took out (their rows stay)."""

from __future__ import annotations

import json

from warehouse.connect import Warehouse


def registered_recipes(wh: Warehouse) -> list[tuple[str, str, str, str]]:
    """(model, version, recipe path, sha256) of every pool model that `scout models add` registered from a recipe,
    at its current version."""
    out = []
    for model, version, recipe in wh.rows("SELECT model, model_version, recipe FROM current_models"
                                          " WHERE recipe IS NOT NULL ORDER BY model"):
        record = json.loads(recipe) if isinstance(recipe, str) else recipe
        if record.get("added") and record.get("path") and record.get("sha256"):
            out.append((model, version, record["path"], record["sha256"]))
    return out


def removed_models(wh: Warehouse) -> set[str]:
    """Models taken out of the pool."""
    return {name for (name,) in wh.rows("SELECT model FROM model_removals")}


def stored_versions(wh: Warehouse, model: str) -> list[tuple[str, int]]:
    """(version, reconstructions) of every version of ``model`` the warehouse has, newest first."""
    return wh.rows("SELECT m.model_version, count(r.recon_id) FROM models m LEFT JOIN reconstructions r"
                   " ON r.model = m.model AND r.model_version = m.model_version WHERE m.model = ?"
                   " GROUP BY ALL ORDER BY max(m.registered_at) DESC", [model])


def remove_model(wh: Warehouse, model: str) -> None:
    from schemas.rows import ModelRemovalRow

    wh.insert("model_removals", [ModelRemovalRow(model=model).to_row()])


def restore_model(wh: Warehouse, model: str) -> bool:
    """Put a removed model back in the pool; False if it was not removed."""
    if model not in removed_models(wh):
        return False
    wh.execute("DELETE FROM model_removals WHERE model = ?", [model])
    return True
