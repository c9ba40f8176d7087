-- Measured per-model medians beside the declared costs: what cost vectors are built from.
CREATE OR REPLACE VIEW model_costs AS
SELECT m.model, m.model_version, m.kind, m.declared_costs,
       median(r.wall_s) FILTER (WHERE r.status = 'ok') AS median_wall_s,
       median(r.peak_mem_mb) FILTER (WHERE r.status = 'ok') AS median_peak_mem_mb,
       count(r.recon_id) AS runs,
       count(r.recon_id) FILTER (WHERE r.status <> 'ok') AS failures
FROM current_models m
LEFT JOIN reconstructions r ON r.model = m.model AND r.model_version = m.model_version
GROUP BY ALL ORDER BY m.kind, m.model;
