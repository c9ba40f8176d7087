-- The current version of each model and metric is the one registered last.
CREATE OR REPLACE VIEW current_models AS
SELECT * FROM models QUALIFY row_number() OVER (PARTITION BY model ORDER BY registered_at DESC, model_version DESC) = 1;
CREATE OR REPLACE VIEW current_metrics AS
SELECT * FROM metrics QUALIFY row_number() OVER (PARTITION BY metric ORDER BY registered_at DESC, metric_version DESC) = 1;
