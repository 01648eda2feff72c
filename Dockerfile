# Trajectory feasibility service, one design's model precomputed at build time (default: the
# paper's five-bar). Any design file of the build context, at a tree depth it affords:
#   docker build --build-arg DESIGN=examples/innocenti-3rpr.json --build-arg RESOLUTION=8 -t feasibility .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    FEASIBILITY_CACHE_DIR=/home/app/.cache/trajectory-feasibility \
    NUMBA_CACHE_DIR=/home/app/.cache/numba

RUN useradd --create-home --uid 1000 app
WORKDIR /home/app/src
COPY --chown=app:app pyproject.toml README.md ./
COPY --chown=app:app region_engine ./region_engine
COPY --chown=app:app app ./app

# the README's install command
RUN pip install .

# the design and depth come after the install, so another design rebuilds only the model's layers
ARG DESIGN=examples/paper-five-bar.json
ARG RESOLUTION=11
COPY --chown=app:app ${DESIGN} /home/app/design.json
# the service reads the same two settings the model is baked with, so start-up only loads it
ENV FEASIBILITY_MANIPULATOR=/home/app/design.json \
    FEASIBILITY_RESOLUTION=${RESOLUTION}

USER app
# precompute the model into the cache (the progress goes to the build log, a line per 10%), and
# compile the small-task kernels into numba's cache (NUMBA_CACHE_DIR: the app user's, whichever copy
# of the sources is imported)
RUN python -m app build

EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD python -c "import urllib.request, sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=4).status != 200)"

CMD ["uvicorn", "app.main:app", "--host", "0.0.0.0", "--port", "8000"]
