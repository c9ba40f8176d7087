-- What each router chose under C0 on each test view, beside the truly best model (policy analysis).
CREATE TABLE evaluation_choices (
    run_id   VARCHAR NOT NULL,
    router   VARCHAR NOT NULL,
    seed     INTEGER NOT NULL,
    view_id  VARCHAR NOT NULL,
    chosen   VARCHAR NOT NULL,
    best     VARCHAR NOT NULL,
    PRIMARY KEY (run_id, router, seed, view_id)
);
