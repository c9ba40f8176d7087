"""Row models: one per warehouse table, its fields the DDL's columns with the DDL's types and nullability."""

from __future__ import annotations

import re

import pytest

from schemas.columns import columns
from schemas.rows import ROW_MODELS, FeatureRow, ReconstructionRow
from warehouse import Warehouse


def ddl(wh: Warehouse) -> dict[str, dict[str, tuple[str, bool, bool]]]:
    """table -> column -> (DuckDB type, nullable, has a default) of every table but schema_migrations."""
    out: dict[str, dict] = {}
    for table, name, dtype, nullable, default in wh.rows(
            "SELECT table_name, column_name, data_type, is_nullable = 'YES', column_default IS NOT NULL"
            " FROM information_schema.columns c JOIN information_schema.tables t USING (table_schema, table_name)"
            " WHERE table_schema = 'main' AND table_type = 'BASE TABLE' AND table_name <> 'schema_migrations'"
            " ORDER BY table_name, ordinal_position"):
        out.setdefault(table, {})[name] = (dtype, nullable, default)
    return out


def test_every_table_has_a_row_model_with_its_columns_types_and_nullability(data_dir):
    tables = ddl(Warehouse(data_dir))
    assert sorted(ROW_MODELS) == sorted(tables) and len(tables) == 23
    for table, cols in tables.items():
        model = columns(ROW_MODELS[table])
        assert list(model) == list(cols), table  # same names, DDL order
        for name, (dtype, nullable, default) in cols.items():
            col = model[name]
            fixed = re.fullmatch(r"(\w+)\[(\d+)\]", dtype)
            if fixed:  # DOUBLE[9]: a list of that many values
                assert (col.sql, col.length) == (fixed[1] + "[]", int(fixed[2])), (table, name)
            elif dtype == "FLOAT[]":  # stored as float32; a Python float on the way in
                assert (col.sql, col.length) == ("DOUBLE[]", None), (table, name)
            else:
                assert (col.sql, col.length) == (dtype, None), (table, name)
            assert col.nullable == nullable, (table, name)
            assert col.required == (not nullable and not default), (table, name)


def test_models_check_their_domain():
    with pytest.raises(ValueError, match="vector has 2 values but dim is 3"):
        FeatureRow(view_id="v", extractor="e", extractor_version="1", dim=3, vector=[0.0, 1.0])
    with pytest.raises(ValueError, match="status"):
        ReconstructionRow(recon_id="r", object_id="o", model="m", model_version="1", status="done")
    row = ReconstructionRow(recon_id="r", object_id="o", model="m", model_version="1", status="ok")
    assert row.to_row() == {"recon_id": "r", "object_id": "o", "model": "m", "model_version": "1", "status": "ok"}
