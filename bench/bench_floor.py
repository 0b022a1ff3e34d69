"""The machine's own real-time floor: a 1 kHz loop in C with no ROS and no Python.

Compiles ``bench/csrc/floor.c`` (a cyclictest-like loop: absolute deadlines,
clock_nanosleep, wake-up latency per period) and runs it plain, then with SCHED_FIFO
and pinned to each CPU in turn. Where this loop itself misses periods or wakes
milliseconds late, so will every node of a real-time graph on this machine: that
figure, not rclpy, bounds what the graph can reach (bench/bench_realtime.py).

    .venv/bin/python bench/bench_floor.py [--seconds 60] [--priority 80]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

SOURCE = Path(__file__).resolve().parent / "csrc" / "floor.c"
PERIOD_US = 1000


def build(out_dir: Path) -> Path:
    """The floor program, compiled with the system's C compiler."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("bench_floor: no C compiler (cc) on PATH")
    exe = out_dir / "floor"
    subprocess.run([cc, "-O2", "-o", str(exe), str(SOURCE)], check=True)
    return exe


def main() -> None:
    """Each variant once: its periods, missed periods and wake-up latency."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-floor-") as tmp:
        exe = build(Path(tmp))
        cpus = sorted(os.sched_getaffinity(0))
        variants = [("plain (normal scheduling, not pinned)", 0, -1)]
        variants += [(f"SCHED_FIFO {args.priority}, pinned to CPU {c}", args.priority, c)
                     for c in cpus]
        print(f"{PERIOD_US} us period, {args.seconds:g} s per variant, {len(cpus)} CPUs, "
              f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        for name, prio, cpu in variants:
            res = subprocess.run([str(exe), str(PERIOD_US), str(args.seconds), str(prio),
                                  str(cpu)], capture_output=True, text=True, check=False)
            line = res.stdout.strip() or res.stderr.strip()
            print(f"  {name:40s} {line}")


if __name__ == "__main__":
    main()
