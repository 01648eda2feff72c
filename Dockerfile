# Trajectory feasibility service: the paper's five-bar, model precomputed at build time.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    FEASIBILITY_CACHE_DIR=/home/app/.cache/trajectory-feasibility

RUN useradd --create-home --uid 1000 app
WORKDIR /home/app/src
COPY --chown=app:app pyproject.toml README.md ./
COPY --chown=app:app region_engine ./region_engine
COPY --chown=app:app app ./app

# the README's install command
RUN pip install .

USER app
# precompute the default model into the cache, so start-up only loads it
RUN python -m app build

EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD python -c "import urllib.request, sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4).status != 200)"

CMD ["uvicorn", "app.main:app", "--host", "0.0.0.0", "--port", "8000"]
