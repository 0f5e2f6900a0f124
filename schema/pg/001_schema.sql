-- 001_schema.sql - the bvhoptd database on PostgreSQL, schema version 1:
-- the tables of schema/schema.sql (SQLite) in PostgreSQL's types, plus the
-- blobs that SQLite keeps in files (here everything is in the database, so
-- daemons on different hosts share nothing else).
--
-- Times are integer milliseconds since the Unix epoch (UTC), from the
-- database's clock. Ids are opaque random strings ^[mj]_[a-z2-7]{20}$.

-- A blob (mesh bytes, binary BVH, PNG) is stored in chunks of at most
-- 256 KiB, written and read one chunk at a time (never whole in memory).
CREATE TABLE blobs (
    id    BIGSERIAL PRIMARY KEY,
    bytes BIGINT NOT NULL
);
CREATE TABLE blob_chunks (
    blob_id BIGINT  NOT NULL REFERENCES blobs (id) ON DELETE CASCADE,
    n       INTEGER NOT NULL,          -- 0, 1, ... in order
    data    BYTEA   NOT NULL,
    PRIMARY KEY (blob_id, n)
);

CREATE TABLE meshes (
    seq        BIGSERIAL PRIMARY KEY,
    id         TEXT    NOT NULL UNIQUE,
    sha256     TEXT    NOT NULL UNIQUE,
    format     TEXT    NOT NULL CHECK (format IN ('obj', 'ply', 'stl', 'off')),
    name       TEXT,
    bytes      BIGINT  NOT NULL,
    triangles  BIGINT  NOT NULL,
    vertices   BIGINT  NOT NULL,
    degenerate BIGINT  NOT NULL,
    lo_x DOUBLE PRECISION NOT NULL, lo_y DOUBLE PRECISION NOT NULL, lo_z DOUBLE PRECISION NOT NULL,
    hi_x DOUBLE PRECISION NOT NULL, hi_y DOUBLE PRECISION NOT NULL, hi_z DOUBLE PRECISION NOT NULL,
    created    BIGINT  NOT NULL,
    blob_id    BIGINT  NOT NULL REFERENCES blobs (id)
);

CREATE TABLE jobs (
    seq        BIGSERIAL PRIMARY KEY,
    id         TEXT    NOT NULL UNIQUE,
    mesh_id    TEXT    NOT NULL,
    status     TEXT    NOT NULL CHECK (status IN ('queued', 'running', 'done', 'failed',
                                                  'cancelled', 'interrupted')),
    params     TEXT    NOT NULL,
    limits     TEXT    NOT NULL,
    clamped    TEXT    NOT NULL DEFAULT '[]',
    created    BIGINT  NOT NULL,
    started    BIGINT,
    finished   BIGINT,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    iteration  BIGINT,
    cost       DOUBLE PRECISION,
    seconds    DOUBLE PRECISION,
    result     TEXT,
    error_code    TEXT,
    error_message TEXT,
    bvh_blob     BIGINT REFERENCES blobs (id),
    image_blob   BIGINT REFERENCES blobs (id),
    heatmap_blob BIGINT REFERENCES blobs (id)
);
CREATE INDEX jobs_by_status ON jobs (status, seq);
CREATE INDEX jobs_by_mesh ON jobs (mesh_id, seq);

CREATE TABLE history (
    job_seq   BIGINT  NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    iteration BIGINT  NOT NULL,
    cost      DOUBLE PRECISION NOT NULL,
    seconds   DOUBLE PRECISION NOT NULL,
    moved     BIGINT  NOT NULL,
    PRIMARY KEY (job_seq, iteration)
);
