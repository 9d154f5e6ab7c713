"""Jobs side by side: they really run at once, results come back as each finishes, and the first
error cancels what has not started."""

import threading

import pytest

from lerobot_skelwam.jobs import WORKER_MALLOC, in_parallel, shared_core_env, worker_malloc_env


def test_jobs_run_at_once_and_an_error_cancels_the_rest(monkeypatch):
    both = threading.Barrier(2, timeout=10)  # passes only when two jobs wait at the same time

    def meet(i: int) -> int:
        both.wait()
        return i

    assert sorted(in_parallel(meet, [(0,), (1,)], jobs=2)) == [0, 1]

    started = []

    def fail_first(i: int) -> int:
        started.append(i)
        if i == 0:
            raise ValueError("job 0 failed")
        return i

    with pytest.raises(ValueError, match="job 0 failed"):
        list(in_parallel(fail_first, [(0,), (1,), (2,)], jobs=1))
    assert started == [0]

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert shared_core_env({"A": "1"}) == {"A": "1", "OMP_NUM_THREADS": "1"}
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert shared_core_env()["OMP_NUM_THREADS"] == "3"


def test_an_eval_workers_allocator_settings_keep_a_users_own():
    assert worker_malloc_env({}) == WORKER_MALLOC == {"MALLOC_MMAP_THRESHOLD_": "65536", "MALLOC_TRIM_THRESHOLD_": "1048576"}
    assert worker_malloc_env({"MALLOC_TRIM_THRESHOLD_": "0", "A": "1"}) == {"MALLOC_MMAP_THRESHOLD_": "65536"}
