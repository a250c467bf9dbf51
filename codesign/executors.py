"""Run a function over many items in parallel, yielding results as they
finish.  Processes, not threads: fmpy is not thread-safe."""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os

__all__ = ["LocalExecutor", "SerialExecutor", "default_workers"]


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


class SerialExecutor:
    """In this process, in order (debugging, a single item, tests)."""

    workers = 1

    def map(self, fn, items):
        for i, item in enumerate(items):
            yield i, fn(item)

    def close(self):
        pass


class LocalExecutor:
    """A pool of worker processes (default: one per core).

    ``map(fn, items)`` yields ``(index, result)`` in completion order; fn and
    items must be picklable.  Workers live as long as the executor, so a
    worker's FMU instance is reused across items.
    """

    def __init__(self, workers: int | None = None):
        self.workers = workers or default_workers()
        # one BLAS thread per worker: the workers already fill the cores, and
        # threaded BLAS on small matrices would only fight over them
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        ctx = multiprocessing.get_context("spawn")
        self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx)

    def map(self, fn, items):
        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        for future in cf.as_completed(futures):
            yield futures[future], future.result()

    def close(self):
        self._pool.shutdown(cancel_futures=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
