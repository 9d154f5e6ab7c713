import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from lerobot_skelwam.embodiments import embodiment_names, load_embodiment

ALL_EMBODIMENTS = embodiment_names()
RIGID_EMBODIMENTS = [n for n in ALL_EMBODIMENTS if n != "feagine_a03"]


REALTIME_TESTS = Path(__file__).parent / "robots"  # real-time controllers, streams and watchdogs


def pytest_addoption(parser):
    parser.addoption("--cpu-load", type=int, default=0, metavar="N",
                     help="run the session beside N busy-loop processes (proves real-time tests do not depend on load)")


@pytest.fixture(scope="session", autouse=True)
def cpu_load(request):
    """``--cpu-load N``: N processes spinning at this process's priority for the whole session."""
    n = request.config.getoption("--cpu-load")
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    yield n
    for proc in spinners:
        proc.kill()
        proc.wait()


# The longest files, longest first, in worker-seconds on the 2-core CI machine (fresh-clone runs of
# 2026-12-18). `make test` hands whole files to its two workers in collection order
# (--dist loadfile --no-loadscope-reorder), so these start first and the short files fill in behind
# them; xdist's own order (most tests first) started the one-test pipeline and ladder files last.
LONGEST_FILES = (
    "test_pipeline.py",  # 612 (341, and the learning ladder's 271 since 2026-12-24)
    "envs/test_libero_cross10_env.py",  # 567
    "dataset_converters/test_scripted_expert.py",  # 254
    "envs/test_cross10_protocol.py",  # 190
    "dataset_converters/test_convert_libero.py",  # 187
    "policies/test_fitted_autoencoder.py",  # 117
    "test_packaging.py",  # 93
)


# The real-time files in the order their two workers take them (`make test` runs them with
# --no-loadscope-reorder): xdist gives a worker another file as soon as it has two tests or fewer left,
# so the JAKA CLI file (two tests, ~95 s) and the short Feagine file go to one worker, the JAKA protocol
# tests and then the Feagine CLI file (~35 s) to the other; in xdist's own order one worker ran all three
# CLI tests (149-155 s for the part, against 131-134 s in this order).
REALTIME_ORDER = (
    "robots/test_lerobot_cli_jaka_mini2.py",
    "robots/test_jaka_mini2.py",
    "robots/test_feagine_a03.py",
    "robots/test_lerobot_cli_feagine_a03.py",
)


def _start_rank(item) -> int:
    root = Path(__file__).parent
    relative = item.path.relative_to(root).as_posix() if item.path.is_relative_to(root) else None
    order = LONGEST_FILES + REALTIME_ORDER
    return order.index(relative) if relative in order else len(order)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if REALTIME_TESTS in item.path.parents:
            item.add_marker(pytest.mark.realtime)
    items.sort(key=_start_rank)  # stable: each file keeps its own order


@pytest.fixture(params=ALL_EMBODIMENTS)
def embodiment(request):
    return load_embodiment(request.param)


@pytest.fixture(params=RIGID_EMBODIMENTS)
def rigid_embodiment(request):
    return load_embodiment(request.param)


@pytest.fixture
def generator():
    return torch.Generator().manual_seed(0)


@pytest.fixture(scope="session")
def reference_assets() -> Path:
    """../shared/assets/reference, named by SKELWAM_REFERENCE_ASSETS (set by the Makefile and CI)."""
    root = os.environ.get("SKELWAM_REFERENCE_ASSETS")
    if not root:
        pytest.skip("SKELWAM_REFERENCE_ASSETS is not set (make test sets it to ../shared/assets/reference)")
    return Path(root)
