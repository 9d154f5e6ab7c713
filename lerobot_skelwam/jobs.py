"""Running CLI jobs (``lerobot-train``, ``lerobot-eval``) side by side on the machine's cores, each
in a process group of its own that goes when its runner goes (an error, Ctrl-C, SIGTERM, SIGHUP)."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from contextlib import contextmanager

_children: set[subprocess.Popen] = set()
_children_lock = threading.Lock()


def shared_core_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: this process's) for a job that shares the cores with others: one intra-op
    thread each, unless ``OMP_NUM_THREADS`` is set already."""
    return {**(os.environ if env is None else env), "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}


# An eval worker's environment, read at its start:
# - glibc's allocator: a block of 64 KiB or more gets a mapping of its own, unmapped when freed, and free memory above
#   1 MiB at the heap's top goes back. With glibc's defaults (a threshold that grows up to 32 MiB) what a LIBERO hard
#   reset frees of the old scene stays with the process, and a worker's peak is 4-43 MB higher at its second unit
#   (6-75 MB at its first; 12 cells, docs/scale.md).
# - numba compiles nothing: robosuite's transform and control utilities (its only user in a worker) run as the Python
#   they are written in. Compiled, they cost 48-53 MB of a worker's peak in 11 of 12 cells (numba's LLVM and the
#   code). A target arm's joint-position control does not use them: the same states bit for bit, the same step time.
#   The Panda's OSC does: its step is ~30% slower, its state 4e-8 rad apart after 40 steps (robosuite's float32
#   rotations, here and in observations such as the EEF quaternion, round apart by about a float32 ulp).
WORKER_ENV = {"MALLOC_MMAP_THRESHOLD_": "65536", "MALLOC_TRIM_THRESHOLD_": "1048576", "NUMBA_DISABLE_JIT": "1"}


def worker_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """The settings of ``WORKER_ENV`` that ``env`` (default: this process's) does not set itself, to add
    to an eval worker's environment (a user's own values are kept)."""
    env = os.environ if env is None else env
    return {k: v for k, v in WORKER_ENV.items() if k not in env}


def in_parallel(fn: Callable, calls: Iterable[tuple], jobs: int) -> Iterator:
    """``fn(*args)`` for every ``args`` in ``calls``, ``jobs`` at a time, yielded as each finishes;
    the first error cancels the calls not started yet and is raised."""
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = [pool.submit(fn, *args) for args in calls]
        try:
            for future in as_completed(futures):
                yield future.result()
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGTERM to ``proc``'s process group, SIGKILL after 5 s."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
            proc.wait(timeout=5)
            return
        except ProcessLookupError:
            return
        except subprocess.TimeoutExpired:
            continue


def kill_children() -> None:
    """Kill every child process group started by ``child_process`` that still runs."""
    with _children_lock:
        running = [p for p in _children if p.poll() is None]
    for proc in running:
        _kill_group(proc)


@contextmanager
def child_process(cmd: list[str], **popen_kwargs) -> Iterator[subprocess.Popen]:
    """``Popen(cmd)`` in a new process group (with whatever it starts itself); the group is killed
    when the ``with`` block is left before it ends (an error, or a signal under ``stop_children_on_signals``)."""
    proc = subprocess.Popen(cmd, start_new_session=True, **popen_kwargs)
    with _children_lock:
        _children.add(proc)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            _kill_group(proc)
        with _children_lock:
            _children.discard(proc)


@contextmanager
def stop_children_on_signals() -> Iterator[None]:
    """While active (in the main thread): SIGINT, SIGTERM and SIGHUP first kill every child group of
    ``child_process`` (they are not in the terminal's group, so Ctrl-C does not reach them), then end
    this process (KeyboardInterrupt, or SystemExit 128 + signal). SIGKILL cannot be caught: kill the
    runner's own group (``kill -- -PGID``) to stop everything then."""
    def stop(signum, _frame):
        kill_children()
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signum)

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
