"""Sweeps over many cases: serial, on this machine's cores, or on a Dask cluster.

Every study of the book (initial states, random instances, scaling runs) is a function applied
to a list of cases.  :func:`map` runs it through joblib: in this process when ``n_jobs=1``, on
a pool of local worker processes by default, and on a ``dask.distributed`` cluster when a
client or a scheduler address is given (joblib's Dask backend).  The results come back in the
cases' order, and with a ``seed`` each case draws from its own random generator, spawned from
the seed by NumPy's ``SeedSequence``: a run gives the same results whatever the number of
workers or machines.

With ``progress`` a ``tqdm.auto`` bar counts the finished cases: a widget in JupyterLab, a
text bar in a terminal.  By default (``progress=None``) the bar is shown only where someone
watches (see :func:`map`), so the book build and the notebook tests (nbval) print nothing.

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

import os
import sys
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from ._threads import single_threaded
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

    Raises
    ------
    ValueError
        If ``seed`` or ``count`` is not a non-negative integer.
    """
    children = np.random.SeedSequence(nonnegative_integer(seed, "seed")).spawn(
        nonnegative_integer(count, "count"))
    return [np.random.default_rng(child) for child in children]


_ON = ("1", "true", "yes", "on")
_OFF = ("0", "false", "no", "off")


def _show_progress(progress) -> bool:
    """Whether :func:`map` shows its bar: ``progress`` if given, else the interactive rule."""
    if isinstance(progress, bool | np.bool_):
        return bool(progress)
    if progress is not None:
        raise ValueError(f"progress must be True, False or None (interactive only); "
                         f"got {short(progress)}")
    setting = os.environ.get("THESISLIB_PROGRESS", "").strip().lower()
    if setting in _ON:
        return True
    if setting in _OFF:
        return False
    if setting:
        raise ValueError(f"the environment variable THESISLIB_PROGRESS must be one of "
                         f"{_ON + _OFF} (or unset); got {setting!r}")
    if "PYTEST_CURRENT_TEST" in os.environ:     # a test, or nbval's kernel started by one
        return False
    if "JPY_SESSION_NAME" in os.environ and "ipykernel" in sys.modules:
        return True                              # a kernel a Jupyter server (JupyterLab) started
    stream = sys.stderr
    try:
        return bool(stream is not None and stream.isatty())
    except (AttributeError, ValueError):        # a closed or unusual stream
        return False


class _NoBar:
    """What :func:`map` updates when it shows no bar."""

    def update(self, count: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _bar(show: bool, total: int):
    if not show:
        return _NoBar()
    from tqdm.auto import tqdm  # imported only when shown: no widget warning in the book

    return tqdm(total=total, desc="sweep", unit="case", file=sys.stderr)


def _run_chunk(setup, func, chunk):
    """One worker's share of a sweep with a ``setup``: build once, apply to every case."""
    with single_threaded():
        resource = setup()
        return [func(resource, *args) for args in chunk]


def _run_case(func, *args):
    """One case in a worker process, with one BLAS thread (the workers fill the cores)."""
    with single_threaded():
        return func(*args)


def map(func: Callable, cases: Iterable, *, seed: int | None = None, n_jobs: int | None = None,
        client: Any = None, setup: Callable | None = None, progress: bool | None = None) -> list:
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
        In other processes (local workers or the cluster's) every case runs with one BLAS and
        OpenMP thread: the workers fill the cores already.
    setup : callable, optional
        ``setup()`` builds what every case needs and is expensive or cannot travel between
        processes (a CasADi solver, say).  The cases are then split into one contiguous chunk
        per worker (``n_jobs`` chunks, or four per cluster worker thread), and each chunk calls
        ``setup`` once.
    progress : bool or None, default None
        Show a ``tqdm.auto`` progress bar of the finished cases on ``sys.stderr`` (a widget in
        JupyterLab, a text bar in a terminal); with a ``setup`` it advances by whole chunks.
        ``None`` shows it only where someone watches: when the environment variable
        ``THESISLIB_PROGRESS`` is ``1`` (or ``0``: never), else not inside a pytest test
        (``PYTEST_CURRENT_TEST``, which covers nbval), else in a kernel started by a Jupyter
        server (JupyterLab sets ``JPY_SESSION_NAME``), else when ``sys.stderr`` is a terminal.
        The book build runs its kernels without a server and without a terminal, so its pages
        show no bar.

    Returns
    -------
    list
        ``[func(case) for case in cases]`` (or with the generators and the resource), in the
        cases' order.

    Raises
    ------
    ValueError
        If ``func`` or ``setup`` is not callable, ``n_jobs`` is not a positive integer, both
        ``n_jobs`` and ``client`` are given, ``client`` is neither a Dask client nor an address,
        ``seed`` is not a non-negative integer, or ``progress`` is not True, False or None (or
        ``THESISLIB_PROGRESS`` is set to something else than 1 or 0).  What ``func`` or
        ``setup`` raises in a case is raised here.

    Examples
    --------
    Twenty seeded starts of a random walk, each case with its own generator (the same draws
    on any number of workers), and a ``setup`` built once per worker:

    >>> walk = lambda steps, rng: float(rng.normal(size=steps).sum())
    >>> ends = map(walk, [100] * 20, seed=3, n_jobs=1)
    >>> len(ends), ends == map(walk, [100] * 20, seed=3, n_jobs=1)
    (20, True)
    >>> map(lambda table, case: table[case], ["a", "c"], setup=lambda: {"a": 1, "c": 3},
    ...     n_jobs=1)
    [1, 3]
    """
    if not callable(func):
        raise ValueError(f"func must be callable; got {short(func)}")
    if setup is not None and not callable(setup):
        raise ValueError(f"setup must be callable (or None); got {short(setup)}")
    show = _show_progress(progress)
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
    bar = _bar(show, len(arguments))
    try:
        return _dispatch(func, setup, arguments, n_jobs, client, bar)
    finally:
        bar.close()


def _dispatch(func, setup, arguments, n_jobs, client, bar) -> list:
    if client is None and (n_jobs == 1 or len(arguments) <= 1):
        if setup is None:
            results: list = []
            for args in arguments:
                results.append(func(*args))
                bar.update(1)
            return results
        results = _run_chunk(setup, func, arguments)
        bar.update(len(results))
        return results

    import joblib

    if client is None:
        jobs = n_jobs or os.cpu_count() or 1
        return _parallel(joblib.Parallel(n_jobs=jobs, return_as="generator"), func, setup,
                         arguments, jobs, bar)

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
        return _parallel(joblib.Parallel(return_as="generator"), func, setup, arguments,
                         4 * threads, bar)


def _parallel(parallel, func, setup, arguments, chunks, bar):
    """Run on joblib's ``parallel`` (results in order, as a generator), advancing ``bar``."""
    import joblib

    if setup is None:
        results: list = []
        for result in parallel(joblib.delayed(_run_case)(func, *args) for args in arguments):
            results.append(result)
            bar.update(1)
        return results
    bounds = np.linspace(0, len(arguments), min(chunks, len(arguments)) + 1).round().astype(int)
    parts = parallel(joblib.delayed(_run_chunk)(setup, func, arguments[a:b])
                     for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a)
    flat: list = []
    for part in parts:
        flat.extend(part)
        bar.update(len(part))
    return flat
