-- One row per (view, model, metric) at the current model and metric versions. View-invariant models'
-- per-object scores are repeated on every view of their object, so routers read one matrix.
CREATE OR REPLACE VIEW score_long AS
WITH cells AS (
    SELECT v.view_id, r.recon_id, r.model, r.model_version, r.status
    FROM views v JOIN reconstructions r ON r.view_id = v.view_id
    UNION ALL
    SELECT v.view_id, r.recon_id, r.model, r.model_version, r.status
    FROM views v JOIN reconstructions r ON r.view_id IS NULL AND r.object_id = v.object_id
)
SELECT v.view_id, o.object_id, o.dataset, o.name AS object_name, o.category, v.protocol, v.elevation,
       v.azimuth, v.lighting, c.model, cm.kind, s.metric, cx.direction, s.value, s.failed, c.status
FROM cells c
JOIN current_models cm ON cm.model = c.model AND cm.model_version = c.model_version
JOIN scores s ON s.recon_id = c.recon_id
JOIN metrics cx ON cx.metric = s.metric AND cx.metric_version = s.metric_version
    -- imported ('release') scores stay visible beside the pipeline's current version of the same metric
    AND (cx.metric_version = 'release'
         OR cx.metric_version = (SELECT k.metric_version FROM current_metrics k WHERE k.metric = cx.metric))
JOIN views v ON v.view_id = c.view_id
JOIN objects o ON o.object_id = v.object_id;
