-- schema.sql - the bvhoptd database (SQLite, WAL mode), schema version 1.
--
-- This file is compiled into the daemon (server/schema_sql.c includes it as
-- migration 1) and applied at start when PRAGMA user_version is below 1.
-- A later change adds schema/migrations/NNN_*.sql as migration NNN and bumps
-- the version; the daemon refuses a database whose version is newer than its own.
--
-- Times are integer milliseconds since the Unix epoch (UTC). Ids are opaque
-- random strings matching ^[mj]_[a-z2-7]{20}$. Mesh contents and job results
-- (BVH, images) are files under the data directory named after these ids;
-- a row is committed only after its files were fsynced and renamed into place.

CREATE TABLE meshes (
    seq        INTEGER PRIMARY KEY AUTOINCREMENT,  -- insertion order (pagination)
    id         TEXT    NOT NULL UNIQUE,            -- m_...; file meshes/<id>.<format>
    sha256     TEXT    NOT NULL UNIQUE,            -- of the uploaded bytes (deduplication)
    format     TEXT    NOT NULL CHECK (format IN ('obj', 'ply', 'stl', 'off')),
    name       TEXT,                               -- multipart file name, display only
    bytes      INTEGER NOT NULL,
    triangles  INTEGER NOT NULL,
    vertices   INTEGER NOT NULL,
    degenerate INTEGER NOT NULL,
    lo_x REAL NOT NULL, lo_y REAL NOT NULL, lo_z REAL NOT NULL,  -- bounds, input frame
    hi_x REAL NOT NULL, hi_y REAL NOT NULL, hi_z REAL NOT NULL,
    created    INTEGER NOT NULL
);

-- The job queue is this table: workers claim the queued job with the lowest seq.
CREATE TABLE jobs (
    seq        INTEGER PRIMARY KEY AUTOINCREMENT,
    id         TEXT    NOT NULL UNIQUE,            -- j_...
    mesh_id    TEXT    NOT NULL,                   -- jobs outlive a deleted mesh
    status     TEXT    NOT NULL CHECK (status IN ('queued', 'running', 'done', 'failed',
                                                  'cancelled', 'interrupted')),
    params     TEXT    NOT NULL,                   -- effective parameters (JSON, caps applied)
    limits     TEXT    NOT NULL,                   -- server caps at submission (JSON)
    clamped    TEXT    NOT NULL DEFAULT '[]',      -- parameters lowered to a cap (JSON array)
    created    INTEGER NOT NULL,
    started    INTEGER,
    finished   INTEGER,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    iteration  INTEGER,                            -- last recorded progress
    cost       REAL,
    seconds    REAL,
    result     TEXT,                               -- summary JSON, as `bvhopt run --json`
                                                   -- without the history
    error_code    TEXT,
    error_message TEXT,
    bvh_file     INTEGER NOT NULL DEFAULT 0,       -- results/<id>.bvh (binary form) exists
    image_file   INTEGER NOT NULL DEFAULT 0,       -- results/<id>.png
    heatmap_file INTEGER NOT NULL DEFAULT 0        -- results/<id>.heat.png
);
CREATE INDEX jobs_by_status ON jobs (status, seq);
CREATE INDEX jobs_by_mesh ON jobs (mesh_id, seq);

-- Cost history, one row per optimizer iteration (batch / sweep); iteration 0
-- is the input tree. Written by the workers in batches (one transaction per
-- batch of rows, not per row).
CREATE TABLE history (
    job_seq   INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    iteration INTEGER NOT NULL,
    cost      REAL    NOT NULL,
    seconds   REAL    NOT NULL,
    moved     INTEGER NOT NULL,
    PRIMARY KEY (job_seq, iteration)
) WITHOUT ROWID;

PRAGMA user_version = 1;
