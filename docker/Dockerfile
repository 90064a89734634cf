# Cadence, the embedded single-node service: SQLite store in /data, in-process jobs.
#   docker build -f docker/Dockerfile -t cadence .
#   docker run -p 8000:8000 -v cadence-data:/data cadence
FROM python:3.11-slim AS base

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    CADENCE_DATA_DIR=/data \
    CADENCE_HOST=0.0.0.0 \
    CADENCE_PORT=8000

# An unprivileged user owns the data volume; the code stays root-owned (read-only to it).
RUN groupadd --system cadence && useradd --system --gid cadence --home-dir /app --no-create-home cadence

WORKDIR /app
# Dependencies first, so code edits do not reinstall them: copy only the metadata,
# install, then copy the code and install it without dependencies.
COPY pyproject.toml README.md ./
COPY motioncore/__init__.py motioncore/__init__.py
COPY service/__init__.py service/__init__.py
RUN pip install ".[scale]" && pip uninstall -y cadence && rm -rf build *.egg-info
COPY motioncore motioncore
COPY service service
RUN pip install --no-deps . && rm -rf build *.egg-info

RUN mkdir -p /data && chown cadence:cadence /data
VOLUME ["/data"]
USER cadence
EXPOSE 8000

# The stdlib only: the slim image has no curl. /healthz answers from the event loop.
HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import os, sys, urllib.request; sys.exit(0 if urllib.request.urlopen(f\"http://127.0.0.1:{os.environ.get('CADENCE_PORT', '8000')}/healthz\", timeout=2).status == 200 else 1)"]

# CADENCE_HOST=0.0.0.0 is the container's own interface; who reaches it is decided by
# `-p`. Publish beyond loopback only with CADENCE_API_KEYS set (the server warns
# at start-up when it listens on 0.0.0.0 without keys).
# `cadence serve` reads CADENCE_* (host, port, data dir, workers, limits) from the
# environment; exec form, so it is PID 1 and gets docker's SIGTERM (graceful stop).
CMD ["cadence", "serve"]
