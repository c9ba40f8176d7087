# scout's scheduled deployments. Needs a real Prefect server (`prefect server start --host 127.0.0.1`;
# schedules do not run on the ephemeral API) with PREFECT_API_URL pointing at it, and the two process
# work pools:
#   prefect work-pool create scout-cpu --type process
#   prefect work-pool create scout-gpu --type process
#   cd <repo> && prefect --no-prompt deploy --all --prefect-file deploy/prefect.yaml
#   prefect worker start --pool scout-cpu        # stop it with SIGINT (it ignores SIGTERM)
#   prefect worker start --pool scout-gpu        # on a host with a GPU (or run `scout serve` instead)
# Pause a schedule with `prefect deployment schedule pause incremental/scout-incremental <schedule-id>`.
# Parameters are the flows' own (flows/deployments.py); data_dir comes from $SCOUT_DATA_DIR at deploy time.
name: scout
prefect-version: 3.9.4

pull:
  - prefect.deployments.steps.set_working_directory:
      directory: "{{ $SCOUT_REPO }}"

deployments:
  - name: scout-incremental
    description: Render, reconstruct, score and featurize whatever is missing (new objects, models, metrics).
    entrypoint: flows/deployments.py:incremental_flow
    parameters:
      data_dir: "{{ $SCOUT_DATA_DIR }}"
      protocols: ["gso15"]
      lightings: ["flash", "surround"]
      size: 256
      models: null
      metrics: null
      dask_address: null
    schedules:
      - cron: "0 2 * * *"        # nightly at 02:00
        timezone: UTC
    work_pool:
      name: scout-gpu             # GPU models run here; CPU-only models run on the same Dask cluster
      work_queue_name: default

  - name: scout-retrain
    description: Retrain the scout router and rerun the evaluation protocol on the current score matrix.
    entrypoint: flows/deployments.py:retrain_flow
    parameters:
      data_dir: "{{ $SCOUT_DATA_DIR }}"
      metric: dcd
      routers: null
      seeds: null
      dask_address: null
    schedules:
      - cron: "0 6 * * 0"        # Sundays at 06:00, after the nightly build
        timezone: UTC
    work_pool:
      name: scout-cpu
      work_queue_name: default
