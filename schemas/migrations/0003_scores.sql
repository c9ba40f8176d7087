-- Registrations (once per reconstruction) and metric scores keyed by (recon, metric, version).
CREATE TABLE registrations (
    recon_id        VARCHAR NOT NULL,
    method          VARCHAR NOT NULL,
    method_version  VARCHAR NOT NULL,
    transform       DOUBLE[16],                -- row-major 4x4 on the unit-sphere-normalized reconstruction
    params          JSON,                      -- normalization, grid size, ICP and DDM settings, scale policy
    chamfer_before  DOUBLE,
    chamfer_after   DOUBLE,
    seconds         DOUBLE,
    created_at      TIMESTAMP NOT NULL DEFAULT current_timestamp,
    PRIMARY KEY (recon_id, method, method_version)
);

CREATE TABLE metrics (
    metric          VARCHAR NOT NULL,
    metric_version  VARCHAR NOT NULL,
    direction       VARCHAR NOT NULL,          -- lower | higher (is better)
    worst_value     DOUBLE NOT NULL,           -- what a failed reconstruction scores
    params          JSON,
    registered_at   TIMESTAMP NOT NULL DEFAULT current_timestamp,
    PRIMARY KEY (metric, metric_version)
);

CREATE TABLE scores (
    recon_id              VARCHAR NOT NULL,
    metric                VARCHAR NOT NULL,
    metric_version        VARCHAR NOT NULL,
    value                 DOUBLE NOT NULL,
    failed                BOOLEAN NOT NULL,    -- the reconstruction failed; value is the worst value
    seconds               DOUBLE,
    registration_version  VARCHAR,
    created_at            TIMESTAMP NOT NULL DEFAULT current_timestamp,
    PRIMARY KEY (recon_id, metric, metric_version)
);
