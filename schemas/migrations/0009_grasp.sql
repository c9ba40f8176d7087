-- Downstream grasping (issue 18): the experiments `scout experiment grasp|pick` ran, the model a router chose for
-- each held-out view, and simulated Franka picks per reconstruction. Grasp metrics themselves live in `scores`.
CREATE TABLE grasp_experiments (
    experiment_id  VARCHAR PRIMARY KEY,           -- hash of the kind, its objects, models and every setting
    kind           VARCHAR NOT NULL,              -- grasp (Table 5) | pick (Table 7)
    routing_id     VARCHAR NOT NULL,              -- the grasp_choices these tables read
    params         JSON,                          -- objects, views, models, router, metric, gripper, attempts
    created_at     TIMESTAMP NOT NULL DEFAULT current_timestamp
);

CREATE TABLE grasp_choices (
    routing_id  VARCHAR NOT NULL,                 -- hash of router, settings, metric, features and score matrix
    view_id     VARCHAR NOT NULL,
    setting     VARCHAR NOT NULL,                 -- novel_view (its object seen in training) | novel_object
    router      VARCHAR NOT NULL,
    metric      VARCHAR NOT NULL,
    chosen      VARCHAR NOT NULL,                 -- the model the router picks at zero cost (C0)
    n_train     INTEGER NOT NULL,                 -- training views
    PRIMARY KEY (routing_id, view_id, setting)
);

CREATE TABLE grasp_picks (
    recon_id      VARCHAR NOT NULL,
    pick_version  VARCHAR NOT NULL,               -- hash of the physics, sampler and protocol settings
    attempts      INTEGER NOT NULL,
    successes     INTEGER NOT NULL,
    executed      INTEGER NOT NULL,               -- attempts that had a Franka proposal to execute
    failed        BOOLEAN NOT NULL,               -- no usable reconstruction or registration: 0 successes
    error         VARCHAR,
    rises         DOUBLE[],                       -- how high the object rose in each executed attempt (m)
    cpu_s         DOUBLE,
    params        JSON,
    created_at    TIMESTAMP NOT NULL DEFAULT current_timestamp,
    PRIMARY KEY (recon_id, pick_version)
);
