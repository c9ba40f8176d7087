-- The paper's appendix analyses (scout experiment ...): one run per (analysis, data, metric, settings); each
-- seed's rows land together, so a rerun computes only the seeds a run lacks. Seeds are rows, not part of a run.
CREATE TABLE experiment_runs (
    run_id      VARCHAR PRIMARY KEY,
    analysis    VARCHAR NOT NULL,              -- proxy_ablation | scalability | sweep | policy
    dataset     VARCHAR NOT NULL,              -- a dataset, 'all', or cross:A,B->C
    metric      VARCHAR NOT NULL,
    params      JSON,                          -- split, scanner option, router settings, analysis options, data
    created_at  TIMESTAMP NOT NULL DEFAULT current_timestamp
);

-- SCOUT's regret per z-hat proxy mode (weighted, true, equal, onehot) on one seed.
CREATE TABLE experiment_proxy_ablation (
    run_id           VARCHAR NOT NULL,
    seed             INTEGER NOT NULL,
    router           VARCHAR NOT NULL,
    z_mode           VARCHAR NOT NULL,
    subspace         VARCHAR NOT NULL,
    regret           DOUBLE NOT NULL,          -- raw mean regret
    baseline_regret  DOUBLE NOT NULL,          -- the input-agnostic router's on the same split
    PRIMARY KEY (run_id, seed, z_mode, subspace)
);

-- Regret as K view-invariant configurations are added (decoupled routers trained once, coupled ones per K).
CREATE TABLE experiment_scalability (
    run_id           VARCHAR NOT NULL,
    seed             INTEGER NOT NULL,
    router           VARCHAR NOT NULL,
    n_invariant      INTEGER NOT NULL,
    subspace         VARCHAR NOT NULL,
    regret           DOUBLE NOT NULL,
    baseline_regret  DOUBLE NOT NULL,
    retrained        BOOLEAN NOT NULL,
    PRIMARY KEY (run_id, seed, router, n_invariant, subspace)
);

-- One setting of one router varied (one sweep per run), value by value.
CREATE TABLE experiment_sweeps (
    run_id           VARCHAR NOT NULL,
    seed             INTEGER NOT NULL,
    router           VARCHAR NOT NULL,
    param            VARCHAR NOT NULL,
    value_index      INTEGER NOT NULL,         -- position in the sweep's list of values
    value            VARCHAR NOT NULL,         -- the router's checked setting value, as JSON text
    subspace         VARCHAR NOT NULL,
    regret           DOUBLE NOT NULL,
    baseline_regret  DOUBLE NOT NULL,
    PRIMARY KEY (run_id, seed, value_index)
);

-- How often each model is chosen against truly best, per group (grid-expected counts over C).
CREATE TABLE experiment_policy (
    run_id       VARCHAR NOT NULL,
    seed         INTEGER NOT NULL,
    router       VARCHAR NOT NULL,
    subspace     VARCHAR NOT NULL,             -- c0 | c
    grouping     VARCHAR NOT NULL,             -- all | category | elevation_band
    group_label  VARCHAR NOT NULL,
    model        VARCHAR NOT NULL,
    chosen       DOUBLE NOT NULL,
    best         DOUBLE NOT NULL,
    n_rows       INTEGER NOT NULL,             -- test rows in the group
    PRIMARY KEY (run_id, seed, router, subspace, grouping, group_label, model)
);
