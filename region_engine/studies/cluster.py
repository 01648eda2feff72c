"""Dask clients for a study: an embedded LocalCluster of worker processes, or a running
cluster by its scheduler address. One thread per worker process: a build is numpy and
Python, so processes, not threads, are what run designs side by side."""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from typing import Any

__all__ = ["local_client", "study_client"]


@contextlib.contextmanager
def local_client(workers: int | None = None) -> Iterator[Any]:
    """A Client on a fresh LocalCluster of `workers` processes (default: one per core), closed after."""
    from distributed import Client, LocalCluster

    n = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:  # fmt: skip
        yield client


@contextlib.contextmanager
def study_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """The client a study runs on: `scheduler` (tcp://host:port) if given, else a LocalCluster."""
    if scheduler is None:
        with local_client(workers) as client:
            yield client
        return
    from distributed import Client

    with Client(scheduler, timeout="20s") as client:
        yield client
