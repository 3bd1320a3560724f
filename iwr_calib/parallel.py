"""Evaluate a vectorized function of a population (one row per individual) on several workers.

Differential evolution (:mod:`iwr_calib.calibrate.de`) and the MCMC samplers
(:mod:`iwr_calib.bayes.sampler`, :mod:`iwr_calib.bayes.emcee_sampler`) evaluate a whole population
at once, ``fn(X (S, k)) -> (S, ...)``.  :class:`RowMap` splits the rows into chunks, evaluates
the chunks where ``workers`` says, and stacks the results in order, so the answer does not depend
on the engine.  ``workers`` may be

* ``None`` or ``1``: this process, one call;
* an ``int`` ``n > 1``: a pool of ``n`` forked processes owned by the :class:`RowMap` (the
  function is handed to the processes once, at the fork, not pickled per call);
* a :class:`concurrent.futures.Executor` (``ThreadPoolExecutor``, ``ProcessPoolExecutor``, ...) or a
  ``dask.distributed.Client`` (anything with ``submit``); a Dask client gets the function once
  (``scatter``, broadcast to every worker) and then only the chunks;
* a map-like callable ``map(fn, chunks)`` returning results or futures (``client.map``,
  ``pool.map``, the builtin ``map``).

Chunk sizes come from the population and the worker count: one chunk per worker slot (processes,
executor threads, Dask threads over all workers), never more chunks than rows, so each worker
makes one call per population and the per-task overhead is paid once per worker, not per row.

The results are bit-identical to one process when ``fn`` computes each row independently of the
others (as the objectives do); a BLAS matrix product over the rows may round differently for
different batch sizes in the last bit.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import Executor
from typing import Any, Union, cast

import numpy as np

__all__ = ["RowMap", "Workers", "chunk_rows", "worker_count"]

Workers = Union[None, int, Executor, Callable[[Callable, Iterable], Iterable], Any]
"""What evaluates population chunks: ``None``/``int``/``Executor``/Dask ``Client``/map-like."""

_FN: Callable | None = None   # the function of a forked pool (set in the parent before the fork)


def _call_global(X: np.ndarray) -> np.ndarray:
    assert _FN is not None
    return _FN(X)


def _apply(fn: Callable, X: np.ndarray) -> np.ndarray:
    return fn(X)


def _owner(workers: Any) -> Any:
    """The object behind a bound ``map`` method (``client.map`` -> ``client``), else ``workers``."""
    return getattr(workers, "__self__", workers)


def worker_count(workers: Workers) -> int:
    """How many rows-chunks ``workers`` can evaluate at once (1 for this process)."""
    if workers is None:
        return 1
    if isinstance(workers, (int, np.integer)) and not isinstance(workers, bool):
        if int(workers) < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        return int(workers)
    owner = _owner(workers)
    nthreads = getattr(owner, "nthreads", None)          # dask.distributed.Client
    if callable(nthreads):
        try:
            total = sum(int(v) for v in nthreads().values())
            if total > 0:
                return total
        except Exception:  # noqa: BLE001 - a client without workers yet: fall back below
            pass
    inner = getattr(owner, "_client", None)              # dask's ClientExecutor
    if inner is not None and inner is not owner:
        return worker_count(inner.map)
    n = getattr(owner, "_max_workers", None)             # concurrent.futures pools
    if isinstance(n, int) and n > 0:
        return n
    n = getattr(owner, "_processes", None)               # multiprocessing.Pool
    if isinstance(n, int) and n > 0:
        return n
    return os.cpu_count() or 1


def chunk_rows(n_rows: int, n_workers: int, chunks: int | None = None) -> list[slice]:
    """Row slices: ``chunks`` of them (default one per worker), never more than ``n_rows``,
    sizes differing by at most one."""
    k = max(1, min(int(n_rows), int(chunks if chunks is not None else n_workers)))
    edges = np.linspace(0, n_rows, k + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


class RowMap:
    """``RowMap(fn, workers)(X)`` equals ``fn(X)`` (rows stacked in order), evaluated in chunks.

    Use it as a context manager (or call :meth:`close`) when ``workers`` is an int: the process
    pool it starts is then shut down.  A given executor, client or map is never shut down.
    """

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], workers: Workers = None, *,
                 chunks: int | None = None) -> None:
        if workers is not None and not isinstance(workers, (int, np.integer)) and not (
                hasattr(workers, "submit") or callable(workers)):
            raise ValueError("workers must be an int, a concurrent.futures.Executor, a dask Client or a "
                             f"map-like callable map(func, iterable), got {type(workers).__name__}")
        self.fn = fn
        self.workers = workers
        self.n_workers = worker_count(workers)
        self.chunks = chunks
        self._pool: Any = None
        self._scattered: Any = None
        self.n_tasks = 0

    @property
    def parallel(self) -> bool:
        """False when everything runs in this process in one call."""
        return not (self.workers is None or (isinstance(self.workers, (int, np.integer)) and self.workers <= 1))

    def __enter__(self) -> RowMap:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Shut down the process pool this map started (if any)."""
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def _parts(self, X: np.ndarray) -> list[np.ndarray]:
        return [X[s] for s in chunk_rows(len(X), self.n_workers, self.chunks)]

    def __call__(self, X: np.ndarray) -> np.ndarray:
        if not self.parallel or len(X) <= 1:
            return self.fn(X)
        parts = self._parts(X)
        self.n_tasks += len(parts)
        w: Any = self.workers   # duck-typed: int, Executor, dask Client or a map-like callable
        if isinstance(w, (int, np.integer)):
            results = self._pool_map(parts)
        elif hasattr(w, "submit") and hasattr(w, "scatter") and hasattr(w, "gather"):   # dask Client
            if self._scattered is None:
                self._scattered = w.scatter(self.fn, broadcast=True, hash=False)
            futures = [w.submit(_apply, self._scattered, p, pure=False) for p in parts]
            results = w.gather(futures)
        elif hasattr(w, "submit"):                                                      # an Executor
            results = [f.result() for f in [w.submit(self.fn, p) for p in parts]]
        else:                                                                           # map-like
            out = list(w(self.fn, parts))
            owner = _owner(w)
            if out and hasattr(out[0], "result"):
                out = owner.gather(out) if hasattr(owner, "gather") else [f.result() for f in out]
            results = out
        return np.concatenate([np.asarray(r) for r in results], axis=0)

    def _pool_map(self, parts: list[np.ndarray]) -> list[np.ndarray]:
        global _FN
        if self._pool is None:
            import multiprocessing as mp

            _FN = self.fn   # inherited by the forked children: never pickled
            try:
                self._pool = mp.get_context("fork").Pool(int(cast(int, self.workers)))
            finally:
                _FN = None
        return self._pool.map(_call_global, parts, chunksize=1)
