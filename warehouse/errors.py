"""Errors of the warehouse layer, each naming the file and what to do."""

from __future__ import annotations

from scout.errors import ScoutError


class WarehouseError(ScoutError):
    """The warehouse file cannot be opened, migrated or written."""


class WarehouseLockedError(WarehouseError):
    """Another process held the warehouse (DuckDB's file lock, or scout's writer lock) for longer than the wait."""

    def __init__(self, message: str, holder: str):
        super().__init__(message)
        self.holder = holder


class QueryError(WarehouseError):
    """A read query failed, or is not a read query (`scout sql`, the report and status only read)."""
