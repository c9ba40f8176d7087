"""Prefect tasks: load inputs by ID/URI, call scout.*, write artifacts atomically, return rows."""
