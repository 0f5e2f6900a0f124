-- 002_leases.sql - PostgreSQL schema version 2: leases, attempts and runs,
-- the same as schema/migrations/002_leases.sql for SQLite (the rule is in
-- schema/README.md "Leases and attempts"). Lease expiry is in the
-- database's clock, so the daemons' clocks do not matter.

ALTER TABLE jobs ADD COLUMN attempts INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN max_attempts INTEGER NOT NULL DEFAULT 1;
ALTER TABLE jobs ADD COLUMN lease_owner TEXT;
ALTER TABLE jobs ADD COLUMN lease_expires BIGINT;
UPDATE jobs SET attempts = 1 WHERE started IS NOT NULL;

CREATE TABLE job_runs (
    job_seq BIGINT  NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    attempt INTEGER NOT NULL,
    owner   TEXT    NOT NULL,
    started BIGINT  NOT NULL,
    ended   BIGINT,
    outcome TEXT,
    PRIMARY KEY (job_seq, attempt)
);
CREATE INDEX jobs_by_lease ON jobs (status, lease_expires);
