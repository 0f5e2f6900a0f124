-- 004_heatmap_before.sql - SQLite schema version 4: the heat map of the
-- built tree beside the final one's (the same as
-- schema/pg/004_heatmap_before.sql). Both maps share one colour scale
-- (core/render.h heat_top); results/<id>.heat0.png, written like the others.

ALTER TABLE jobs ADD COLUMN heatmap0_file INTEGER NOT NULL DEFAULT 0;
