"""One module per router family; scout.routing.registry names them (kept empty to avoid import cycles)."""
