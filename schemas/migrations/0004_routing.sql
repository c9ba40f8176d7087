-- Image features (computed once per view and extractor version) and trained routers.
CREATE TABLE features (
    view_id            VARCHAR NOT NULL,
    extractor          VARCHAR NOT NULL,
    extractor_version  VARCHAR NOT NULL,
    dim                INTEGER NOT NULL,
    vector             FLOAT[] NOT NULL,
    created_at         TIMESTAMP NOT NULL DEFAULT current_timestamp,
    PRIMARY KEY (view_id, extractor, extractor_version)
);

CREATE TABLE router_runs (
    run_id            VARCHAR PRIMARY KEY,
    router            VARCHAR NOT NULL,
    dataset           VARCHAR NOT NULL,
    metric            VARCHAR NOT NULL,
    extractor         VARCHAR NOT NULL,
    params            JSON,
    models            JSON,                    -- model list with kinds and costs, in column order
    train_fingerprint VARCHAR NOT NULL,        -- hash of the training matrix and features
    n_train           INTEGER,
    artifact_uri      VARCHAR,
    seconds           DOUBLE,
    created_at        TIMESTAMP NOT NULL DEFAULT current_timestamp
);
