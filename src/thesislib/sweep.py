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


def map(func: Callable, cases: Iterable, *, seed: int | None = None, n_jobs: int | None = None,
        client: Any = None, progress: bool = False) -> list:
    """Apply ``func`` to every case, possibly in parallel, and return the results in order.

    Parameters
    ----------
    func : callable
        ``func(case)``, or ``func(case, rng)`` when a ``seed`` is given.  It must be picklable
        by cloudpickle (functions defined in a notebook are) when it runs in other processes.
    cases : iterable
        The cases; consumed once.
    seed : int, optional
        With a seed, case ``k`` receives generator ``k`` of :func:`case_generators`.
    n_jobs : int, optional
        Local worker processes: default one per core (``os.cpu_count()``); 1 runs in this
        process, with no pool.  Ignored with a ``client`` (the cluster decides); giving both is
        refused.
    client : dask.distributed.Client or str, optional
        A Dask client, or the address of a scheduler (``"tcp://host:8786"``) to connect to for
        this call.  The cases then run on the cluster's workers through joblib's Dask backend.
    progress : bool, default False
        Print joblib's progress messages.

    Returns
    -------
    list
        ``[func(case) for case in cases]`` (or with the generators), in the cases' order.

    Raises
    ------
    ValueError
        If ``func`` is not callable, ``n_jobs`` is not a positive integer, or both ``n_jobs``
        and ``client`` are given.
    """
    if not callable(func):
        raise ValueError(f"func must be callable; got {short(func)}")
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
        return [func(*args) for args in arguments]

    import joblib

    verbose = 5 if progress else 0
    if client is None:
        jobs = n_jobs or os.cpu_count() or 1
        return builtins.list(joblib.Parallel(n_jobs=jobs, verbose=verbose)(
            joblib.delayed(func)(*args) for args in arguments))

    from dask.distributed import Client

    if isinstance(client, str):
        # joblib connects to the scheduler for this call (and closes nothing of the caller's)
        config: dict[str, Any] = {"scheduler_host": client}
    elif isinstance(client, Client):
        config = {"client": client}
    else:
        raise ValueError(f"client must be a dask.distributed.Client or a scheduler address; "
                         f"got {short(client)}")
    with joblib.parallel_config(backend="dask", wait_for_workers_timeout=60, **config):
        return builtins.list(joblib.Parallel(verbose=verbose)(
            joblib.delayed(func)(*args) for args in arguments))
