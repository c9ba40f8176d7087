-- The model pool and every reconstruction it produced (failures are rows too).
CREATE TABLE models (
    model          VARCHAR NOT NULL,
    model_version  VARCHAR NOT NULL,
    kind           VARCHAR NOT NULL,           -- viewpoint_dependent | view_invariant
    inputs         VARCHAR[],                  -- rgb, depth, mask, K, cam_to_world, mesh
    declared_costs JSON,                       -- named numbers: latency_s, gpu_memory_gb, capture_s, ...
    resources      JSON,                       -- Dask resources, e.g. {"GPU": 1}
    recipe         JSON,                       -- external-command recipe, when there is one
    registered_at  TIMESTAMP NOT NULL DEFAULT current_timestamp,
    PRIMARY KEY (model, model_version)
);

CREATE TABLE reconstructions (
    recon_id       VARCHAR PRIMARY KEY,        -- scout.ids.recon_id(view_id or object_id, model, version)
    view_id        VARCHAR,                    -- NULL for view-invariant models
    object_id      VARCHAR NOT NULL,
    model          VARCHAR NOT NULL,
    model_version  VARCHAR NOT NULL,
    status         VARCHAR NOT NULL,           -- ok | failed | timeout
    error          VARCHAR,
    mesh_uri       VARCHAR,
    mesh_sha256    VARCHAR,
    wall_s         DOUBLE,
    peak_mem_mb    DOUBLE,
    created_at     TIMESTAMP NOT NULL DEFAULT current_timestamp
);
CREATE INDEX reconstructions_object ON reconstructions (object_id);
