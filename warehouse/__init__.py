"""DuckDB access for scout: connect + migrate, idempotent writes, planning queries, named views."""

from warehouse.connect import Warehouse, default_data_dir

__all__ = ["Warehouse", "default_data_dir"]
