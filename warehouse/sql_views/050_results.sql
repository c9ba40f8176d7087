-- Evaluation results normalized as the paper's tables: mean regret / the input-agnostic router's mean.
CREATE OR REPLACE VIEW regret_summary AS
WITH per AS (
    SELECT run_id, dataset, metric, router, subspace, avg(regret) AS mean_regret,
           stddev_pop(regret) / sqrt(count(*)) AS se_regret, count(*) AS seeds
    FROM evaluations GROUP BY ALL
)
SELECT p.*, p.mean_regret / nullif(b.mean_regret, 0) AS normalized_regret,
       p.se_regret / nullif(b.mean_regret, 0) AS normalized_se
FROM per p LEFT JOIN per b ON b.run_id = p.run_id AND b.subspace = p.subspace AND b.router = 'mean'
ORDER BY p.run_id, p.subspace, normalized_regret;
