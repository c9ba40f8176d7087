-- Per-model costs of the current versions: measured medians (wall time; peak memory of the model's whole process
-- tree; peak GPU memory where a GPU was visible, NULL where none was) beside the declared costs, and the two
-- costs routers use with where each came from (warehouse/costs.py reads latency_s and memory_gb from here).
-- latency_s: the measured median wall time, else the declared latency_s, plus a declared capture_s (a scanner's
-- capture, which the robot waits for too). memory_gb: the measured GPU peak of a model that used the GPU, else a
-- declared gpu_memory_gb above 0, else the measured peak RAM of its process tree (CPU models declare 0 GPU memory).
CREATE OR REPLACE VIEW model_costs AS
WITH measured AS (
    SELECT m.model, m.model_version, m.kind, m.declared_costs,
           median(r.wall_s) FILTER (WHERE r.status = 'ok') AS median_wall_s,
           median(r.peak_mem_mb) FILTER (WHERE r.status = 'ok') AS median_peak_mem_mb,
           median(r.peak_gpu_mem_mb) FILTER (WHERE r.status = 'ok') AS median_peak_gpu_mem_mb,
           count(r.recon_id) AS runs,
           count(r.recon_id) FILTER (WHERE r.status <> 'ok') AS failures,
           TRY_CAST(m.declared_costs->>'latency_s' AS DOUBLE) AS declared_latency_s,
           TRY_CAST(m.declared_costs->>'gpu_memory_gb' AS DOUBLE) AS declared_gpu_memory_gb,
           coalesce(TRY_CAST(m.declared_costs->>'capture_s' AS DOUBLE), 0) AS capture_s
    FROM current_models m
    LEFT JOIN reconstructions r ON r.model = m.model AND r.model_version = m.model_version
    GROUP BY ALL
)
SELECT model, model_version, kind, declared_costs, median_wall_s, median_peak_mem_mb, runs, failures,
       median_peak_gpu_mem_mb, declared_latency_s, declared_gpu_memory_gb,
       coalesce(median_wall_s, declared_latency_s, 0) + capture_s AS latency_s,
       CASE WHEN median_wall_s IS NOT NULL THEN 'measured' WHEN declared_latency_s IS NOT NULL THEN 'declared'
            ELSE 'none' END || CASE WHEN capture_s > 0 THEN ' + declared capture' ELSE '' END AS latency_from,
       coalesce(nullif(median_peak_gpu_mem_mb, 0) / 1024.0, nullif(declared_gpu_memory_gb, 0),
                median_peak_mem_mb / 1024.0, declared_gpu_memory_gb, 0) AS memory_gb,
       CASE WHEN nullif(median_peak_gpu_mem_mb, 0) IS NOT NULL THEN 'measured GPU'
            WHEN nullif(declared_gpu_memory_gb, 0) IS NOT NULL THEN 'declared GPU'
            WHEN median_peak_mem_mb IS NOT NULL THEN 'measured RAM'
            WHEN declared_gpu_memory_gb IS NOT NULL THEN 'declared GPU' ELSE 'none' END AS memory_from
FROM measured ORDER BY kind, model;
