-- Evaluation protocol results: one row per (run, router, seed, subspace), curves per deferral family.
CREATE TABLE evaluation_runs (
    run_id      VARCHAR PRIMARY KEY,
    dataset     VARCHAR NOT NULL,
    metric      VARCHAR NOT NULL,
    params      JSON,                          -- seeds, split, scanner option, grids, hyper-parameters
    created_at  TIMESTAMP NOT NULL DEFAULT current_timestamp
);

CREATE TABLE evaluations (
    run_id    VARCHAR NOT NULL,
    dataset   VARCHAR NOT NULL,
    metric    VARCHAR NOT NULL,
    router    VARCHAR NOT NULL,
    seed      INTEGER NOT NULL,
    subspace  VARCHAR NOT NULL,                -- c0 | c | c_dep | latency | memory | latency_memory
    regret    DOUBLE,                          -- raw mean regret (not normalized)
    aiq       DOUBLE,                          -- deferral families only
    extras    JSON,                            -- per-model always-choose regrets, hull AIQ, ...
    PRIMARY KEY (run_id, router, seed, subspace)
);

CREATE TABLE evaluation_curves (
    run_id    VARCHAR NOT NULL,
    router    VARCHAR NOT NULL,
    seed      INTEGER NOT NULL,
    family    VARCHAR NOT NULL,                -- latency | memory | latency_memory
    cost      DOUBLE[] NOT NULL,               -- mean cost per lambda
    utility   DOUBLE[] NOT NULL,               -- normalized mean utility per lambda
    PRIMARY KEY (run_id, router, seed, family)
);
