-- Datasets, ground-truth objects and their views (rendered or real).
CREATE TABLE datasets (
    dataset      VARCHAR PRIMARY KEY,          -- user-facing name, a safe path component
    source       VARCHAR NOT NULL,             -- builtin | ycb-pip | gso | ycb | bigbird | folder | npz
    root_uri     VARCHAR,                      -- where the source files live (NULL for builtin)
    params       JSON,                         -- how the source was read (seed, object count, ...)
    created_at   TIMESTAMP NOT NULL DEFAULT current_timestamp
);

CREATE TABLE objects (
    object_id       VARCHAR PRIMARY KEY,       -- scout.ids.object_id(dataset, name)
    dataset         VARCHAR NOT NULL,
    name            VARCHAR NOT NULL,
    category        VARCHAR,
    mesh_uri        VARCHAR,                   -- file:// or fsspec URL; NULL for imported score-only data
    mesh_sha256     VARCHAR,
    texture_uri     VARCHAR,
    units           VARCHAR,                   -- units of the mesh file; loaders convert to metres
    n_vertices      INTEGER,
    n_faces         INTEGER,
    watertight      BOOLEAN,
    bounding_radius DOUBLE,                    -- metres, in the canonical frame
    valid           BOOLEAN NOT NULL,
    error           VARCHAR,                   -- why the object is invalid
    source_meta     JSON,
    created_at      TIMESTAMP NOT NULL DEFAULT current_timestamp,
    UNIQUE (dataset, name)
);

CREATE TABLE views (
    view_id       VARCHAR PRIMARY KEY,         -- scout.ids.view_id(object, protocol, elev, azim, lighting, renderer)
    object_id     VARCHAR NOT NULL,
    protocol      VARCHAR NOT NULL,            -- gso15 | ycb13 | custom:... | bigbird | imported
    elevation     DOUBLE,                      -- degrees above the support plane
    azimuth       DOUBLE,                      -- degrees about +z
    distance      DOUBLE,                      -- camera centre to the object centre, metres
    lighting      VARCHAR NOT NULL,            -- flash | surround | real | ...
    width         INTEGER,
    height        INTEGER,
    K             DOUBLE[9],                   -- row-major pinhole intrinsics (pixels)
    cam_to_world  DOUBLE[16],                  -- row-major, OpenCV axes (x right, y down, z forward)
    image_uri     VARCHAR,
    depth_uri     VARCHAR,                     -- float32 .npy, z-depth in metres, 0 = background
    mask_uri      VARCHAR,
    camera_uri    VARCHAR,                     -- camera JSON (K, cam_to_world, near, far)
    image_sha256  VARCHAR,
    renderer      VARCHAR NOT NULL,            -- renderer config version (part of view_id)
    created_at    TIMESTAMP NOT NULL DEFAULT current_timestamp
);
CREATE INDEX views_object ON views (object_id);
