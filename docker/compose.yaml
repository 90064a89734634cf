# docker compose -f docker/compose.yaml up --build
#   → the embedded single-node service on http://127.0.0.1:8000, data in the
#     named volume "cadence-data" (survives `down`; `down -v` deletes it).
name: cadence

services:
  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: cadence:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      CADENCE_DATA_DIR: /data
      CADENCE_WORKERS: "2"
      CADENCE_MAX_QUEUED_JOBS: "1000"
    volumes:
      - cadence-data:/data
    restart: unless-stopped
    # Shutdown waits up to 10 s for running jobs (then they become "interrupted").
    stop_grace_period: 20s
    # The image's HEALTHCHECK polls /healthz.

  # --- scale-out profile (issue 7, owned by "scale"): `docker compose --profile scale up` ---
  # (api ×2, worker ×2, redis, postgres go here)

volumes:
  cadence-data:
