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


def pytest_collection_modifyitems(config, items):
    for item in items:
        if REALTIME_TESTS in Path(item.fspath).parents:
            item.add_marker(pytest.mark.realtime)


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
