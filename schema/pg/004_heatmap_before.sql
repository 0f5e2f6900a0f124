-- 004_heatmap_before.sql - PostgreSQL schema version 4: the heat map of the
-- built tree beside the final one's, the same as
-- schema/migrations/004_heatmap_before.sql for SQLite.

ALTER TABLE jobs ADD COLUMN heatmap0_blob BIGINT REFERENCES blobs (id);
