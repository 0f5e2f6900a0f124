-- 002_leases.sql - SQLite schema version 2: leases, attempts and runs
-- (the same columns as schema/pg/002_leases.sql; the rule is in
-- schema/README.md "Leases and attempts").
--
-- A worker claims a queued job by moving it to running with attempts + 1
-- and a lease (owner, expiry in ms); it renews the lease while it runs. A job
-- whose lease expired is queued again while attempts < max_attempts, else it
-- becomes interrupted. Every write of a running job names (seq, attempts),
-- so a run whose lease expired can change nothing.

ALTER TABLE jobs ADD COLUMN attempts INTEGER NOT NULL DEFAULT 0;      -- runs started
ALTER TABLE jobs ADD COLUMN max_attempts INTEGER NOT NULL DEFAULT 1;  -- runs allowed
ALTER TABLE jobs ADD COLUMN lease_owner TEXT;                         -- daemon, while running
ALTER TABLE jobs ADD COLUMN lease_expires INTEGER;                    -- ms, while running
UPDATE jobs SET attempts = 1 WHERE started IS NOT NULL;

-- One row per run (claim) of a job: who ran it, when, and how it ended
-- (done, failed, cancelled, interrupted, or expired: its lease ran out).
CREATE TABLE job_runs (
    job_seq INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    attempt INTEGER NOT NULL,
    owner   TEXT    NOT NULL,
    started INTEGER NOT NULL,
    ended   INTEGER,
    outcome TEXT,
    PRIMARY KEY (job_seq, attempt)
) WITHOUT ROWID;
