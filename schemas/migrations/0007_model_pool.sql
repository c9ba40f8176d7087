-- The model pool beyond the code (issue 14): models taken out of the pool (their rows stay), GPU memory per
-- run, and which inputs (rgb, mask, depth, elevation) an extractor consumed for each feature vector.
CREATE TABLE model_removals (
    model       VARCHAR PRIMARY KEY,           -- out of the pool until `scout models add` puts it back
    removed_at  TIMESTAMP NOT NULL DEFAULT current_timestamp
);

ALTER TABLE reconstructions ADD COLUMN peak_gpu_mem_mb DOUBLE;  -- NULL where no GPU was visible, never 0 for that

ALTER TABLE features ADD COLUMN inputs VARCHAR[];  -- what the extractor read for this view
-- Features stored before this migration were computed from every input their view had (tasks/features.py):
-- the handcrafted extractor reads mask, depth and elevation, the backbones the mask only.
UPDATE features SET inputs = list_filter([
        'rgb',
        CASE WHEN v.mask_uri IS NOT NULL THEN 'mask' END,
        CASE WHEN v.depth_uri IS NOT NULL AND features.extractor = 'handcrafted' THEN 'depth' END,
        CASE WHEN v.elevation IS NOT NULL AND features.extractor = 'handcrafted' THEN 'elevation' END],
    lambda x: x IS NOT NULL)
FROM views v
WHERE v.view_id = features.view_id AND (features.extractor = 'handcrafted' OR features.extractor LIKE 'backbone:%');
