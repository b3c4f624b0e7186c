"""Sweeps over many cases: serial, on this machine's cores, or on a Dask cluster.

Every study of the book (initial states, random instances, scaling runs) is a function applied
to a list of cases.  :func:`map` runs it through joblib: in this process when ``n_jobs=1``, on
a pool of local worker processes by default, and on a ``dask.distributed`` cluster when a
client or a scheduler address is given (joblib's Dask backend).  The results come back in the
cases' order, and with a ``seed`` each case draws from its own random generator, spawned from
the seed by NumPy's ``SeedSequence``: a run gives the same results whatever the number of
workers or machines.

Examples
--------
>>> from thesislib import sweep
>>> sweep.map(lambda case: case**2, [1, 2, 3], n_jobs=1)
[1, 4, 9]
>>> draws = sweep.map(lambda case, rng: case + rng.integers(10), [0, 0], seed=1, n_jobs=1)
>>> draws == sweep.map(lambda case, rng: case + rng.integers(10), [0, 0], seed=1, n_jobs=2)
True
"""

from __future__ import annotations

import builtins
import os
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from ._validate import nonnegative_integer, short

__all__ = ["map", "case_generators"]


def case_generators(seed: int, count: int) -> list[np.random.Generator]:
    """Independent random generators, one per case, spawned from one seed.

    Parameters
    ----------
    seed : int
        Non-negative seed.
    count : int
        Number of cases.

    Returns
    -------
    list of numpy.random.Generator
        Generator ``k`` depends only on ``seed`` and ``k``.
    """
    children = np.random.SeedSequence(nonnegative_integer(seed, "seed")).spawn(
        nonnegative_integer(count, "count"))
    return [np.random.default_rng(child) for child in children]


def _run_chunk(setup, func, chunk):
    """One worker's share of a sweep with a ``setup``: build once, apply to every case."""
    resource = setup()
    return [func(resource, *args) for args in chunk]


def map(func: Callable, cases: Iterable, *, seed: int | None = None, n_jobs: int | None = None,
        client: Any = None, setup: Callable | None = None, progress: bool = False) -> list:
    """Apply ``func`` to every case, possibly in parallel, and return the results in order.

    Parameters
    ----------
    func : callable
        ``func(case)``, or ``func(case, rng)`` when a ``seed`` is given; with a ``setup``, its
        result comes first: ``func(resource, case[, rng])``.  It must be picklable by cloudpickle
        (functions defined in a notebook are) when it runs in other processes.
    cases : iterable
        The cases; consumed once.
    seed : int, optional
        With a seed, case ``k`` receives generator ``k`` of :func:`case_generators`.
    n_jobs : int, optional
        Local worker processes: default one per core (``os.cpu_count()``); 1 runs in this
        process, with no pool.  Giving it together with a ``client`` is refused (the cluster
        decides).
    client : dask.distributed.Client or str, optional
        A Dask client, or the address of a scheduler (``"tcp://host:8786"``) to connect to for
        this call.  The cases then run on the cluster's workers through joblib's Dask backend.
    setup : callable, optional
        ``setup()`` builds what every case needs and is expensive or cannot travel between
        processes (a CasADi solver, say).  The cases are then split into one contiguous chunk
        per worker (``n_jobs`` chunks, or four per cluster worker thread), and each chunk calls
        ``setup`` once.
    progress : bool, default False
        Print joblib's progress messages.

    Returns
    -------
    list
        ``[func(case) for case in cases]`` (or with the generators and the resource), in the
        cases' order.

    Raises
    ------
    ValueError
        If ``func`` or ``setup`` is not callable, ``n_jobs`` is not a positive integer, or both
        ``n_jobs`` and ``client`` are given.
    """
    if not callable(func):
        raise ValueError(f"func must be callable; got {short(func)}")
    if setup is not None and not callable(setup):
        raise ValueError(f"setup must be callable (or None); got {short(setup)}")
    cases = list(cases)
    if n_jobs is not None:
        n_jobs = nonnegative_integer(n_jobs, "n_jobs")
        if n_jobs == 0:
            raise ValueError("n_jobs must be a positive integer (1 runs serially); got 0")
        if client is not None:
            raise ValueError("give n_jobs or client, not both: a cluster decides its own workers")
    arguments: list[tuple] = [(case,) for case in cases]
    if seed is not None:
        arguments = [(case, rng) for case, rng in zip(cases, case_generators(seed, len(cases)),
                                                      strict=True)]
    if client is None and (n_jobs == 1 or len(cases) <= 1):
        if setup is None:
            return [func(*args) for args in arguments]
        return _run_chunk(setup, func, arguments)

    import joblib

    verbose = 5 if progress else 0
    if client is None:
        jobs = n_jobs or os.cpu_count() or 1
        return _parallel(joblib.Parallel(n_jobs=jobs, verbose=verbose), func, setup, arguments,
                         jobs)

    from dask.distributed import Client

    if isinstance(client, str):
        # joblib connects to the scheduler for this call (and closes nothing of the caller's)
        config: dict[str, Any] = {"scheduler_host": client}
        threads = 1
    elif isinstance(client, Client):
        config = {"client": client}
        threads = max(1, sum(client.nthreads().values()))
    else:
        raise ValueError(f"client must be a dask.distributed.Client or a scheduler address; "
                         f"got {short(client)}")
    with joblib.parallel_config(backend="dask", wait_for_workers_timeout=60, **config):
        return _parallel(joblib.Parallel(verbose=verbose), func, setup, arguments, 4 * threads)


def _parallel(parallel, func, setup, arguments, chunks):
    import joblib

    if setup is None:
        return builtins.list(parallel(joblib.delayed(func)(*args) for args in arguments))
    bounds = np.linspace(0, len(arguments), min(chunks, len(arguments)) + 1).round().astype(int)
    parts = parallel(joblib.delayed(_run_chunk)(setup, func, arguments[a:b])
                     for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a)
    return [result for part in parts for result in part]
