-- 003_batches.sql - SQLite schema version 3: batches, the fair-share queue
-- and idempotency keys (the same tables as schema/pg/003_batches.sql; the
-- rules are in schema/README.md "Batches" and server/README.md "Fair share").
--
-- A batch is one request for many meshes: it owns the jobs it created
-- (jobs.batch_seq) and lists its members in order (batch_jobs; with
-- skip_done a member may be an older done job of any batch or none).
-- Fair share: every queued job belongs to a group - its batch, or the job
-- alone - and a worker claims the job with the lowest (turn, seq): the group
-- served least recently, its oldest job. A batch takes a new ticket of the
-- queue_turns counter when it is submitted and each time one of its jobs is
-- claimed (back to the end of the line); a single job takes the current
-- ticket without a new one (so it queues behind whatever went to the end of
-- the line before it, by seq, and its submission writes no extra row).

CREATE TABLE batches (
    seq      INTEGER PRIMARY KEY AUTOINCREMENT,
    id       TEXT    NOT NULL UNIQUE,             -- b_...
    request  TEXT    NOT NULL,                    -- {"params", "overrides", "skip_done"} as given
    limits   TEXT    NOT NULL,                    -- server caps at submission (JSON)
    total    INTEGER NOT NULL,                    -- members (rows of batch_jobs)
    created  INTEGER NOT NULL,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    turn     INTEGER NOT NULL                     -- fair share ticket (see above)
);

CREATE TABLE batch_jobs (
    batch_seq INTEGER NOT NULL REFERENCES batches (seq) ON DELETE CASCADE,
    pos       INTEGER NOT NULL,                   -- 0, 1, ... the order of mesh_ids
    job_seq   INTEGER NOT NULL REFERENCES jobs (seq),
    PRIMARY KEY (batch_seq, pos)
) WITHOUT ROWID;

ALTER TABLE jobs ADD COLUMN batch_seq INTEGER REFERENCES batches (seq); -- the batch that made it
ALTER TABLE jobs ADD COLUMN turn INTEGER;        -- a single job's ticket (NULL: its batch's)
UPDATE jobs SET turn = seq;
CREATE INDEX jobs_by_batch ON jobs (batch_seq) WHERE batch_seq IS NOT NULL;

CREATE TABLE queue_turns (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    n  INTEGER NOT NULL                          -- the last ticket handed out
);
INSERT INTO queue_turns (id, n) SELECT 1, COALESCE(max(seq), 0) FROM jobs;

-- Idempotency-Key of POST /v1/jobs (kind 'job') and POST /v1/batches
-- ('batch'): a retry with the same key and the same request gets the first
-- answer's resource; with another request, 422.
CREATE TABLE idempotency_keys (
    kind        TEXT    NOT NULL CHECK (kind IN ('job', 'batch')),
    key         TEXT    NOT NULL,
    fingerprint TEXT    NOT NULL,                -- SHA-256 of the request as accepted
    target      TEXT    NOT NULL,                -- the job or batch id it created
    created     INTEGER NOT NULL,
    PRIMARY KEY (kind, key)
) WITHOUT ROWID;
