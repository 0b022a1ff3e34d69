"""Run every benchmark of ``bench/`` in turn (``make bench``); each prints its own figures."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPTS = ("bench_simulate.py", "bench_estimators.py", "bench_training.py", "bench_bags.py",
           "bench_graph.py")


def main() -> int:
    """Run the scripts with this interpreter; returns the number that failed."""
    here = Path(__file__).resolve().parent
    failed = 0
    for name in SCRIPTS:
        print(f"\n=== {name}", flush=True)
        failed += subprocess.run([sys.executable, str(here / name)], check=False).returncode != 0
    return failed


if __name__ == "__main__":
    sys.exit(main())
