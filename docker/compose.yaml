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
      # The container listens on 0.0.0.0, so without keys the server warns at start-up;
      # the port is published on loopback only. Publishing it wider? Set keys:
      #   CADENCE_API_KEYS=key1,key2 docker compose -f docker/compose.yaml up
      CADENCE_API_KEYS: ${CADENCE_API_KEYS:-}
      # A page on another origin calling the API (comma-separated origins):
      CADENCE_CORS_ORIGINS: ${CADENCE_CORS_ORIGINS:-}
    volumes:
      - cadence-data:/data
    restart: unless-stopped
    # Shutdown waits up to 10 s for running jobs (then they become "interrupted").
    stop_grace_period: 20s
    # The image's HEALTHCHECK polls /healthz.

  # --- scale-out profile (issue 7, owned by "scale"): `docker compose --profile scale up` ---
  # Two API replicas (http://127.0.0.1:8001 and :8002; put any load balancer in
  # front), two Celery workers, Redis as the broker, PostgreSQL as the shared
  # store. Any replica answers for any job: all state is in PostgreSQL.
  #   docker compose -f docker/compose.yaml --profile scale up --build \
  #       scale-api-1 scale-api-2 scale-worker          # without the single-node "api"
  #   docker compose -f docker/compose.yaml --profile scale up --scale scale-worker=4 ...
  scale-api-1: &scale-api
    profiles: ["scale"]
    image: cadence:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "127.0.0.1:8001:8000"
    environment: &scale-env
      CADENCE_QUEUE_BACKEND: celery
      CADENCE_BROKER_URL: redis://redis:6379/0
      CADENCE_STORE_BACKEND: postgres
      CADENCE_DATABASE_URL: postgresql://cadence:cadence@postgres:5432/cadence
      CADENCE_DATA_DIR: /data
      CADENCE_MAX_QUEUED_JOBS: "10000"
      # A worker that dies loses its lease after this; its job is re-run elsewhere.
      CADENCE_JOB_LEASE_S: "30"
    depends_on:
      redis:
        condition: service_healthy
      postgres:
        condition: service_healthy
    restart: unless-stopped
    # The image's HEALTHCHECK polls /healthz.

  scale-api-2:
    <<: *scale-api
    ports:
      - "127.0.0.1:8002:8000"

  scale-worker:
    profiles: ["scale"]
    image: cadence:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command: ["cadence", "worker", "--concurrency", "1", "--loglevel", "info"]
    environment: *scale-env
    deploy:
      replicas: 2
    depends_on:
      redis:
        condition: service_healthy
      postgres:
        condition: service_healthy
    restart: unless-stopped
    # SIGTERM is Celery's warm shutdown: the running job finishes first.
    stop_grace_period: 60s
    healthcheck:
      disable: true  # the image's check polls /healthz, which a worker does not serve

  redis:
    profiles: ["scale"]
    image: redis:7-alpine
    # Append-only file: queued task messages survive a broker restart.
    command: ["redis-server", "--appendonly", "yes", "--save", ""]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  postgres:
    profiles: ["scale"]
    image: postgres:16-alpine
    environment:
      POSTGRES_USER: cadence
      POSTGRES_PASSWORD: cadence
      POSTGRES_DB: cadence
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U cadence -d cadence"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

volumes:
  cadence-data:
  redis-data:
  postgres-data:
