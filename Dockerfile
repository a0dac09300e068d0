# The prefpolicy service: `prefpolicy serve` on port 8000, sessions in SQLite under /data
# (a volume) by default; pass another --db (see docker-compose.yml) for PostgreSQL.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app
# An editable install: the Alembic migrations and the browser app are found
# beside the package (backend/, migrations/, frontend/), as in a checkout.
COPY pyproject.toml README.md ./
COPY backend ./backend
COPY migrations ./migrations
COPY frontend ./frontend
RUN pip install -e ".[postgres]"

# Unprivileged: the server needs to write only its SQLite folder, and numba's cache of
# the compiled rollout, compiled here once (numba checks it can write where it reads).
ENV NUMBA_CACHE_DIR=/app/.numba-cache
RUN useradd --system --uid 10001 --user-group --home-dir /data --no-create-home prefpolicy \
    && mkdir -p /data && chown prefpolicy:prefpolicy /data \
    && python -c "from prefpolicy.core.sim.compiled import main; main()" && chown -R prefpolicy:prefpolicy /app/.numba-cache
USER prefpolicy
VOLUME ["/data"]

EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4).status != 200)"]

# The database of every prefpolicy command in the container (`prefpolicy users add NAME`…).
ENV PREFPOLICY_DB=sqlite:////data/prefpolicy.sqlite
ENTRYPOINT ["prefpolicy"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000", "--db", "sqlite:////data/prefpolicy.sqlite"]
