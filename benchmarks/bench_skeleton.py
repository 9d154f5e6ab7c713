"""Throughput and latency of batched FK + centerline + canonical encoding, per embodiment.

    python benchmarks/bench_skeleton.py [--repeats 50]

Targets (2-core CPU): >= 100,000 states/s at batch 1024 and <= 2 ms at batch 1 for every rigid arm.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from lerobot_skelwam.embodiments import embodiment_names, load_embodiment
from lerobot_skelwam.skeleton import TaskFrame

TARGET_STATES_PER_S = 100_000
TARGET_LATENCY_MS = 2.0


def _time(fn, repeats: int) -> list[float]:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--dtype", choices=["float32", "float64"], default="float32")
    args = parser.parse_args()
    dtype = getattr(torch, args.dtype)
    frame = TaskFrame()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, {args.dtype}")
    print(f"{'embodiment':<14} {'kind':<9} {'b1 median ms':>12} {'b1 states/s':>12} {'b1024 states/s':>15} {'x target':>9}  ok")
    failures = []
    for name in embodiment_names():
        e = load_embodiment(name)
        g = torch.Generator().manual_seed(0)
        x1 = e.random_configurations(1, g, dtype=dtype)
        xb = e.random_configurations(1024, g, dtype=dtype)
        jaw1, jawb = torch.ones(1, dtype=dtype), torch.ones(1024, dtype=dtype)
        with torch.no_grad():
            t1 = statistics.median(_time(lambda: e.canonical_state(x1, jaw1, frame), args.repeats))
            tb = statistics.median(_time(lambda: e.canonical_state(xb, jawb, frame), max(5, args.repeats // 5)))
        rate = 1024 / tb
        rigid = e.group != "continuum"
        ok = (rate >= TARGET_STATES_PER_S and t1 * 1e3 <= TARGET_LATENCY_MS) if rigid else True
        if not ok:
            failures.append(name)
        kind = "rigid" if rigid else "pcc"
        print(f"{name:<14} {kind:<9} {t1 * 1e3:>12.3f} {1 / t1:>12.0f} {rate:>15.0f} {rate / TARGET_STATES_PER_S:>8.1f}x  {'yes' if ok else 'NO'}")
    print(f"targets: >= {TARGET_STATES_PER_S} states/s at batch 1024, <= {TARGET_LATENCY_MS} ms at batch 1 (rigid arms)")
    print("all targets met" if not failures else f"targets missed: {', '.join(failures)}")


if __name__ == "__main__":
    main()
