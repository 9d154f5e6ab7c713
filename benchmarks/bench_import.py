"""Import time: the package alone (names load on first use) against the plugin's full registration.

    python benchmarks/bench_import.py [--repeats 3]

Each figure is the best of ``--repeats`` fresh interpreters: ``import lerobot_skelwam`` (goal < 2 s),
``lerobot_skelwam.load_embodiment('ur5e')`` (torch, MuJoCo, the registry) and ``import
lerobot_policy_skelwam`` (what LeRobot's CLIs import: every config type registered, which pulls in
LeRobot's policy, env and processor stacks).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

CASES = {
    "import lerobot_skelwam": "import lerobot_skelwam",
    "load_embodiment('ur5e')": "import lerobot_skelwam; lerobot_skelwam.load_embodiment('ur5e')",
    "import lerobot_policy_skelwam": "import lerobot_policy_skelwam",
}
GOAL_S = 2.0


def best_seconds(code: str, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    baseline = best_seconds("pass", args.repeats)
    print(f"{'case':32s} {'seconds':>8s}  (interpreter start {baseline:.2f} s included)")
    for name, code in CASES.items():
        seconds = best_seconds(code, args.repeats)
        note = f"   goal < {GOAL_S:.0f} s: {seconds / GOAL_S:.2f} of it" if name == "import lerobot_skelwam" else ""
        print(f"{name:32s} {seconds:8.2f}{note}")


if __name__ == "__main__":
    main()
