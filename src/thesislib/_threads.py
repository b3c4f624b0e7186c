"""One BLAS and OpenMP thread inside the library's closed loops and sweep workers.

A closed loop calls NumPy and SciPy on arrays of a few numbers thousands of times. Their BLAS
(OpenBLAS, one thread per core by default) gains nothing from threads on such arrays, but its
threads compete for the cores with whatever else runs: on this project's two-core machine,
with two other processes busy, the path-following step took ten times as long as with one
thread (``benchmarks/bench_mpc_vehicles.py`` measures it, idle and loaded). A sweep's worker
processes are as many as the cores already, so a thread pool in each of them only
oversubscribes the machine. :func:`single_threaded` limits every thread pool that
``threadpoolctl`` finds to one thread for the duration of a ``with`` block and restores the
caller's limits afterwards.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from threadpoolctl import threadpool_limits

__all__ = ["single_threaded", "single_threaded_call"]

F = TypeVar("F", bound=Callable[..., Any])


_depth = 0   # how many single_threaded blocks are open in this process


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Limit BLAS and OpenMP to one thread inside the ``with`` block.

    Setting the limits takes about 2 ms (``threadpoolctl`` looks up the loaded libraries), so
    a block opened inside another one sets nothing: the outer limit is in place.
    """
    global _depth
    if _depth:
        yield
        return
    _depth += 1
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        _depth -= 1


def single_threaded_call(function: F) -> F:
    """Decorate ``function`` so that its body runs under :func:`single_threaded`."""

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with single_threaded():
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
