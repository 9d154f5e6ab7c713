"""Jobs side by side: they really run at once, results come back as each finishes, and the first
error cancels what has not started. An eval worker's environment keeps a user's own values, and in it
robosuite's numba-compiled math runs as Python with the compiled results."""

import json
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

from lerobot_skelwam.jobs import WORKER_ENV, in_parallel, shared_core_env, worker_env

# robosuite's numba-compiled functions that OSC calls every simulation step, on fixed inputs
_ROBOSUITE_MATH = """
import json, sys, numpy as np
import robosuite.utils.control_utils as C, robosuite.utils.transform_utils as T
rng = np.random.default_rng(0)
R = [T.quat2mat(q / np.linalg.norm(q)) for q in rng.normal(size=(8, 4))]
A = rng.normal(size=(7, 7)); M = A @ A.T + 7 * np.eye(7); J = rng.normal(size=(6, 7))
out = {"compiled": hasattr(T.mat2quat, "py_func"), "quat": [T.mat2quat(r).tolist() for r in R],
       "error": [C.orientation_error(a, b).tolist() for a, b in zip(R, R[1:])],
       "opspace": [m.tolist() for m in C.opspace_matrices(M, J, J[:3], J[3:])]}
json.dump(out, sys.stdout)
"""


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


def test_an_eval_workers_environment_keeps_a_users_own():
    assert worker_env({}) == WORKER_ENV == {"MALLOC_MMAP_THRESHOLD_": "65536", "MALLOC_TRIM_THRESHOLD_": "1048576",
                                            "NUMBA_DISABLE_JIT": "1"}
    assert worker_env({"MALLOC_TRIM_THRESHOLD_": "0", "NUMBA_DISABLE_JIT": "0", "A": "1"}) == {"MALLOC_MMAP_THRESHOLD_": "65536"}


def test_a_worker_runs_robosuites_compiled_math_as_python_with_the_same_results():
    def run(numba: dict[str, str]) -> dict:
        env = {**os.environ, **WORKER_ENV, **numba}
        return json.loads(subprocess.run([sys.executable, "-c", _ROBOSUITE_MATH], env=env, capture_output=True,
                                         text=True, check=True).stdout)

    compiled, worker = run({"NUMBA_DISABLE_JIT": "0"}), run({})
    assert compiled["compiled"] and not worker["compiled"]
    # robosuite casts rotations to float32: compiled and as Python they round apart by about a float32 ulp (6e-8)
    np.testing.assert_allclose(worker["quat"], compiled["quat"], rtol=0, atol=3e-7)
    np.testing.assert_allclose(worker["error"], compiled["error"], rtol=0, atol=1e-6)
    for ours, theirs in zip(worker["opspace"], compiled["opspace"], strict=True):  # float64 throughout
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
