"""scout core: pure functions and classes on arrays and meshes (no Prefect, no DuckDB)."""

__version__ = "0.1.0"
