# scout's cluster topology on one Docker host: a Prefect API, a Dask scheduler, CPU workers and an optional
# GPU worker (`docker compose --profile gpu up`). Build the image from the repository with scout installed
# (`pip install -e .`); SCOUT_IMAGE names it. Every container mounts the same volume at /data, the shared
# data directory; run the flow process in the same network:
#   docker compose run --rm cli scout pipeline --source ycb-pip --dask-address tcp://scheduler:8786
x-scout: &scout
  image: ${SCOUT_IMAGE:-scout:latest}
  environment: &env
    SCOUT_DATA_DIR: /data
    PREFECT_API_URL: http://prefect:4200/api
    PREFECT_HOME: /data/prefect
    DO_NOT_TRACK: "1"
    PREFECT_SERVER_ANALYTICS_ENABLED: "false"
    PREFECT_UI_ENABLED: "false"
    PYOPENGL_PLATFORM: egl
    DASK_DISTRIBUTED__WORKER__DAEMON: "False"
  volumes:
    - scout-data:/data

services:
  prefect:
    <<: *scout
    command: ["prefect", "server", "start", "--host", "0.0.0.0", "--port", "4200"]
    ports: ["4200:4200"]

  scheduler:
    <<: *scout
    command: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786", "--no-dashboard"]
    ports: ["8786:8786"]

  cpu-worker:
    <<: *scout
    command: ["dask", "worker", "tcp://scheduler:8786", "--nworkers", "2", "--nthreads", "1", "--no-dashboard"]
    depends_on: [scheduler, prefect]
    deploy:
      replicas: 2

  gpu-worker:
    <<: *scout
    profiles: ["gpu"]
    command: ["dask", "worker", "tcp://scheduler:8786", "--nworkers", "1", "--nthreads", "1",
              "--resources", "GPU=1", "--no-dashboard"]
    depends_on: [scheduler, prefect]
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]

  cli:
    <<: *scout
    profiles: ["cli"]
    command: ["scout", "--help"]
    depends_on: [scheduler, prefect]

volumes:
  scout-data:
