-- Counts per stage and dataset, and the objects that could not be used (with why).
CREATE OR REPLACE VIEW stage_counts AS
SELECT d.dataset,
       (SELECT count(*) FROM objects o WHERE o.dataset = d.dataset) AS objects,
       (SELECT count(*) FROM objects o WHERE o.dataset = d.dataset AND NOT o.valid) AS invalid_objects,
       (SELECT count(*) FROM views v JOIN objects o USING (object_id) WHERE o.dataset = d.dataset) AS views,
       (SELECT count(*) FROM reconstructions r JOIN objects o USING (object_id) WHERE o.dataset = d.dataset) AS reconstructions,
       (SELECT count(*) FROM reconstructions r JOIN objects o USING (object_id)
         WHERE o.dataset = d.dataset AND r.status <> 'ok') AS failed_reconstructions,
       (SELECT count(*) FROM scores s JOIN reconstructions r USING (recon_id) JOIN objects o USING (object_id)
         WHERE o.dataset = d.dataset) AS scores,
       (SELECT count(*) FROM features f JOIN views v USING (view_id) JOIN objects o USING (object_id)
         WHERE o.dataset = d.dataset) AS features
FROM datasets d ORDER BY d.dataset;

CREATE OR REPLACE VIEW invalid_objects AS
SELECT dataset, name, mesh_uri, error FROM objects WHERE NOT valid ORDER BY dataset, name;
