"""thesislib.sweep: the same results serially, on local processes and on a Dask cluster."""

import numpy as np
import pytest

from thesislib import reorg, sweep


def study_case(n, rng):
    """One seeded random reorganisation, solved by the DP with a separation."""
    starts, targets, _ = reorg.random_instance(rng, n, spacing=15.0)
    return reorg.reorganize(starts, targets, (1.0, 0.5), separation=15.0).time


CASES = [3, 4, 3, 5, 4, 3]


def test_serial_and_two_processes_give_the_same_results_in_order():
    serial = sweep.map(study_case, CASES, seed=7, n_jobs=1)
    parallel = sweep.map(study_case, CASES, seed=7, n_jobs=2)
    assert parallel == serial
    assert len(set(serial)) > 1               # the cases differ: the order is really checked


def test_a_local_dask_cluster_gives_the_same_results():
    distributed = pytest.importorskip("dask.distributed")
    serial = sweep.map(study_case, CASES, seed=7, n_jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        on_cluster = sweep.map(study_case, CASES, seed=7, client=client)
        by_address = sweep.map(study_case, CASES, seed=7, client=cluster.scheduler_address)
        with_setup = sweep.map(_square_with, range(7), setup=lambda: 10, client=client)
    assert with_setup == [10 + k**2 for k in range(7)]
    assert on_cluster == serial
    assert by_address == serial


def test_generators_depend_on_the_seed_and_the_index_only():
    first = [g.random() for g in sweep.case_generators(3, 4)]
    again = [g.random() for g in sweep.case_generators(3, 4)[:2]]
    assert first[:2] == again and len(set(first)) == 4
    assert first != [g.random() for g in sweep.case_generators(4, 4)]


def test_without_a_seed_the_function_gets_the_case_only():
    assert sweep.map(np.square, [1, 2, 3], n_jobs=2) == [1, 4, 9]


@pytest.mark.parametrize("arguments, message", [
    (dict(func=3, cases=[1]), "func"),
    (dict(func=abs, cases=[1], n_jobs=0), "n_jobs"),
    (dict(func=abs, cases=[1], n_jobs=-1), "n_jobs"),
    (dict(func=abs, cases=[1], n_jobs=2, client="tcp://localhost:1"), "not both"),
    (dict(func=abs, cases=[1], client=42), "client"),
    (dict(func=abs, cases=[1], seed=-1), "seed"),
])
def test_bad_arguments_name_themselves(arguments, message):
    with pytest.raises(ValueError, match=message):
        sweep.map(**arguments)


def _square_with(offset, case):
    return offset + case**2


def test_setup_runs_once_per_chunk_and_keeps_the_order():
    built = []

    def setup():
        built.append(1)
        return 10

    serial = sweep.map(_square_with, range(7), setup=setup, n_jobs=1)
    assert serial == [10 + k**2 for k in range(7)] and len(built) == 1
    assert sweep.map(_square_with, range(7), setup=lambda: 10, n_jobs=2) == serial
    with pytest.raises(ValueError, match="setup"):
        sweep.map(_square_with, range(3), setup=5)


def test_progress_true_draws_a_bar_of_every_case_on_stderr(capfd):
    assert sweep.map(np.square, range(5), n_jobs=1, progress=True) == [0, 1, 4, 9, 16]
    err = capfd.readouterr().err
    assert "5/5" in err and "100%" in err


def test_progress_true_counts_parallel_and_chunked_cases(capfd):
    assert sweep.map(np.square, range(6), n_jobs=2, progress=True) == [0, 1, 4, 9, 16, 25]
    assert "6/6" in capfd.readouterr().err
    assert sweep.map(_square_with, range(7), setup=lambda: 10, n_jobs=2,
                     progress=True) == [10 + k**2 for k in range(7)]
    assert "7/7" in capfd.readouterr().err


def test_progress_false_writes_nothing(capfd):
    assert sweep.map(np.square, range(5), n_jobs=1, progress=False) == [0, 1, 4, 9, 16]
    assert sweep.map(np.square, range(5), n_jobs=2, progress=False) == [0, 1, 4, 9, 16]
    captured = capfd.readouterr()
    assert captured.err == "" and captured.out == ""


def test_progress_by_default_is_off_under_pytest_even_on_a_terminal(monkeypatch, capfd):
    monkeypatch.delenv("THESISLIB_PROGRESS", raising=False)
    monkeypatch.setattr(sweep.sys.stderr, "isatty", lambda: True, raising=False)
    sweep.map(np.square, range(3), n_jobs=1)
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("environment, tty, shown", [
    ({}, True, True),                                   # a terminal
    ({}, False, False),                                 # the book build, a script piped to a file
    ({"PYTEST_CURRENT_TEST": "t"}, True, False),        # a test or nbval
    ({"JPY_SESSION_NAME": "ch08.ipynb"}, False, True),  # a kernel JupyterLab started
    ({"THESISLIB_PROGRESS": "0"}, True, False),
    ({"THESISLIB_PROGRESS": "1"}, False, True),
])
def test_the_default_follows_the_documented_rule(monkeypatch, environment, tty, shown):
    for name in ("THESISLIB_PROGRESS", "PYTEST_CURRENT_TEST", "JPY_SESSION_NAME"):
        monkeypatch.delenv(name, raising=False)
    for name, value in environment.items():
        monkeypatch.setenv(name, value)
    monkeypatch.setitem(sweep.sys.modules, "ipykernel", sweep.sys.modules.get("ipykernel", sweep))

    class Stream:
        def isatty(self):
            return tty

    monkeypatch.setattr(sweep.sys, "stderr", Stream())
    assert sweep._show_progress(None) is shown
    assert sweep._show_progress(True) is True and sweep._show_progress(False) is False


@pytest.mark.parametrize("value", ["yes", 1, 0.5, [True]])
def test_progress_other_than_a_bool_or_none_is_refused(value):
    with pytest.raises(ValueError, match="progress"):
        sweep.map(np.square, [1], n_jobs=1, progress=value)


def test_a_bad_progress_setting_in_the_environment_is_refused(monkeypatch):
    monkeypatch.setenv("THESISLIB_PROGRESS", "sometimes")
    with pytest.raises(ValueError, match="THESISLIB_PROGRESS"):
        sweep.map(np.square, [1], n_jobs=1)
