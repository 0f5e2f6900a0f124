-- 003_batches.sql - PostgreSQL schema version 3: batches, the fair-share
-- queue and idempotency keys, the same as schema/migrations/003_batches.sql
-- for SQLite (read its comments; the tickets come from a sequence here).

CREATE TABLE batches (
    seq      BIGSERIAL PRIMARY KEY,
    id       TEXT    NOT NULL UNIQUE,
    request  TEXT    NOT NULL,
    limits   TEXT    NOT NULL,
    total    INTEGER NOT NULL,
    created  BIGINT  NOT NULL,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    turn     BIGINT  NOT NULL
);

CREATE TABLE batch_jobs (
    batch_seq BIGINT  NOT NULL REFERENCES batches (seq) ON DELETE CASCADE,
    pos       INTEGER NOT NULL,
    job_seq   BIGINT  NOT NULL REFERENCES jobs (seq),
    PRIMARY KEY (batch_seq, pos)
);

ALTER TABLE jobs ADD COLUMN batch_seq BIGINT REFERENCES batches (seq);
ALTER TABLE jobs ADD COLUMN turn BIGINT;
UPDATE jobs SET turn = seq;
CREATE INDEX jobs_by_batch ON jobs (batch_seq) WHERE batch_seq IS NOT NULL;

CREATE SEQUENCE queue_turns;
SELECT setval('queue_turns', COALESCE((SELECT max(seq) FROM jobs), 0) + 1, false);

CREATE TABLE idempotency_keys (
    kind        TEXT    NOT NULL CHECK (kind IN ('job', 'batch')),
    key         TEXT    NOT NULL,
    fingerprint TEXT    NOT NULL,
    target      TEXT    NOT NULL,
    created     BIGINT  NOT NULL,
    PRIMARY KEY (kind, key)
);
