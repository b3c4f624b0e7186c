"""One BLAS thread inside the closed loops and the sweep workers (thesislib._threads)."""

import joblib
import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from thesislib import mpc, sweep, unicycle_mpc
from thesislib._threads import single_threaded


def _threads() -> list[int]:
    return [pool["num_threads"] for pool in threadpool_info()]


def test_single_threaded_limits_and_restores():
    with threadpool_limits(limits=2):                 # the caller's own setting
        before = _threads()
        with single_threaded():
            assert set(_threads()) == {1}
            with single_threaded():                   # nested: still one, still restored
                assert set(_threads()) == {1}
            assert set(_threads()) == {1}
        assert _threads() == before
    assert 2 in before                                # so the limit did change something


def test_the_closed_loop_runs_with_one_thread_and_gives_the_callers_back():
    seen = []

    def actuation(i, u):
        seen.append(max(_threads(), default=1))
        return u

    with threadpool_limits(limits=2):
        before = _threads()
        mpc.run_mpc(unicycle_mpc.stabilizer(), [0.0, 1.0, np.pi / 2], 0.3, actuation=actuation)
        assert _threads() == before
    assert seen == [1, 1, 1]


def _threads_in_worker(case):
    return case, max(_threads(), default=1)


def test_sweep_workers_run_with_one_thread():
    # joblib's own default for its workers is already one thread here (two workers, two
    # cores); with two allowed, the sweep's limit is the one that shows
    with joblib.parallel_config(backend="loky", inner_max_num_threads=2):
        results = sweep.map(_threads_in_worker, [0, 1, 2, 3], n_jobs=2)
    assert [case for case, _ in results] == [0, 1, 2, 3]
    assert {threads for _, threads in results} == {1}
    with threadpool_limits(limits=2):                  # in this process, with a setup
        chunk = sweep.map(lambda resource, case: _threads_in_worker(case), [0, 1], n_jobs=1,
                          setup=lambda: None)
        assert 2 in _threads()
    assert {threads for _, threads in chunk} == {1}
