"""The data contract: row models (pydantic) and numbered DuckDB migrations (schemas/migrations/)."""
