-- The current version of each model and metric is the one registered last; a model taken out of the pool
-- (`scout models remove`, table model_removals) has none: its rows stay in the tables, outside every view.
CREATE OR REPLACE VIEW current_models AS
SELECT * FROM models WHERE model NOT IN (SELECT model FROM model_removals)
QUALIFY row_number() OVER (PARTITION BY model ORDER BY registered_at DESC, model_version DESC) = 1;
CREATE OR REPLACE VIEW current_metrics AS
SELECT * FROM metrics QUALIFY row_number() OVER (PARTITION BY metric ORDER BY registered_at DESC, metric_version DESC) = 1;
