"""Speed-up of the batch commands on a local Dask cluster (``--workers``).

Prints: wall time of ``experiment montecarlo --plants 40`` and of ``train-all --presets
rig`` with ``--workers 1`` and ``--workers 2`` and the speed-up; the task sizes (seconds
per plant; per data, restart, assembly and pruning task of train-all, timed in process)
and the overhead per task (an empty task's round trip on a two-worker cluster) as a
share of them; the wall time of ``montecarlo --plants 200 --workers 2``; and an
extrapolation to 16 workers (T(n) = S + P/n fitted to the one- and two-worker runs,
bounded below by the longest chain of tasks; for train-all also from the measured parts).
Usage: .venv/bin/python bench/bench_scaleout.py [--restarts R] [--big 200] [--skip-train]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
VARY = "plant.T2=0.5:2,plant.Tc=0.8:1.25,plant.eps=0:0.04"


def _timed(*args: str) -> float:
    """Wall seconds of ``twomass ARGS`` (which must succeed)."""
    t0 = time.perf_counter()
    proc = subprocess.run([str(BIN / "twomass"), *args], capture_output=True, text=True,
                          check=False)
    if proc.returncode != 0:
        raise SystemExit(f"twomass {' '.join(args)} failed: {proc.stderr.strip()[-400:]}")
    return time.perf_counter() - t0


def _montecarlo(root: Path, plants: int, workers: int) -> float:
    out = root / f"mc{plants}_{workers}"
    return _timed("experiment", "montecarlo", "--out", str(out), "--plants", str(plants),
                  "--seed", "1", "--vary", VARY, "--workers", str(workers))


def _train_all(root: Path, workers: int, restarts: int | None) -> float:
    extra = [] if restarts is None else ["--restarts", str(restarts)]
    # One --work folder: the model files record their training bags' paths.
    return _timed("train-all", "--presets", "rig", "--work", str(root / "work"),
                  "--models", str(root / f"models{workers}"), "--workers", str(workers),
                  *extra)


def _train_tasks(root: Path, restarts: int | None) -> list[tuple[str, float]]:
    """(name, seconds) of every task of ``train-all --presets rig``, run in process."""
    from twomass_sim.cluster import Engine
    from twomass_sim.trainall import train_all

    eng = Engine()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        train_all(["rig"], work=root / "work", models=root / "models_sizes",
                  restarts=restarts, engine=eng)
    return eng.times


def _overhead(n: int = 200) -> tuple[float, float]:
    """Seconds per empty task on a two-worker cluster, and to start that cluster."""
    from twomass_sim.cluster import Engine, Task

    t0 = time.perf_counter()
    with Engine(workers=2) as eng:
        eng.run([Task("warm", abs, (0,))], "start")
        t_start = time.perf_counter() - t0
        t0 = time.perf_counter()
        eng.run([Task(f"t{i}", abs, (i,)) for i in range(n)], "empty")
        # Two workers share the tasks: each task's cost to one worker is twice this.
        return 2 * (time.perf_counter() - t0) / n, t_start


def _extrapolate(t1: float, t2: float, n: int, longest: float) -> tuple[float, float, float]:
    """T(n) from T = S + P/n through (1, t1) and (2, t2), at least S + longest."""
    p = max(2 * (t1 - t2), 0.0)
    s = t1 - p
    return max(s + p / n, s + longest), s, p


def main() -> None:
    """Run the measurements and print them."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=40)
    ap.add_argument("--big", type=int, default=200, help="plants of the long run")
    ap.add_argument("--restarts", type=int, default=None, help="train-all restarts "
                    "(default: train-all's own)")
    ap.add_argument("--skip-train", action="store_true")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-scaleout-"))
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}, "
          f"{os.cpu_count()} CPUs")
    try:
        per_task, t_start = _overhead()
        print(f"local cluster of 2 workers: {t_start:.1f} s to start; an empty task "
              f"{1000 * per_task:.1f} ms of a worker's time")
        m1 = _montecarlo(root, args.plants, 1)
        m2 = _montecarlo(root, args.plants, 2)
        plant_s = m1 / args.plants
        print(f"montecarlo --plants {args.plants} (open loop, 4 estimators): --workers 1 "
              f"{m1:.1f} s, --workers 2 {m2:.1f} s: {m1 / m2:.2f}x; task = one plant, "
              f"{plant_s:.2f} s; overhead per task {100 * per_task / plant_s:.2f} %")
        est, s, p = _extrapolate(m1, m2, 16, plant_s)
        rounds = math.ceil(args.plants / 16)
        print(f"  16 workers (extrapolated): {max(est, s + rounds * plant_s):.1f} s "
              f"({m1 / max(est, s + rounds * plant_s):.1f}x); serial part S = {s:.1f} s "
              f"(start, draws, plots), parallel P = {p:.1f} s; {rounds} plants per worker")
        if not args.skip_train:
            t1 = _train_all(root, 1, args.restarts)
            t2 = _train_all(root, 2, args.restarts)
            same = all((root / "models1" / f.relative_to(root / "models2")).read_bytes()
                       == f.read_bytes() for f in (root / "models2").rglob("*.json"))
            how = "" if args.restarts is None else f" --restarts {args.restarts}"
            print(f"train-all --presets rig{how}: --workers 1 {t1:.1f} s, --workers 2 "
                  f"{t2:.1f} s: {t1 / t2:.2f}x; model files the same bytes: {same}")
            sizes = _train_tasks(root, args.restarts)
            kinds: dict[str, list[float]] = {}
            for name, sec in sizes:
                kind = ("data" if name.endswith(" data") else "restart" if " restart " in
                        name else "prune" if "_opt" in name else "assembly")
                kinds.setdefault(kind, []).append(sec)
            busy = sum(sec for _, sec in sizes)
            print(f"  tasks in process: {len(sizes)}, {busy:.1f} s in all; " + "; ".join(
                f"{k} {len(v)} x {min(v):.2f}-{max(v):.2f} s" for k, v in kinds.items()))
            mean = busy / len(sizes)
            print(f"  overhead per task {100 * per_task / mean:.2f} % of the mean task "
                  f"({mean:.2f} s), {100 * per_task / min(kinds['restart']):.2f} % of the "
                  "smallest restart")
            # The longest chain: data, the slowest restart, assembly, then its pruning.
            chain = max(kinds["restart"]) + max(kinds.get("prune", [0.0]))
            est, s, p = _extrapolate(t1, t2, 16, chain)
            print(f"  16 workers (extrapolated, T = S + P/n): {est:.1f} s ({t1 / est:.1f}x); "
                  f"S = {s:.1f} s, longest chain {chain:.1f} s (a restart, then a pruning)")
            # The same from what was measured apart: the serial part is what the tasks
            # leave of the one-worker run; two workers stretch each task by the factor
            # `slow` (two tasks at once on two cores share caches and memory).
            serial = max(t1 - busy, 0.0)
            slow = max(2 * (t2 - serial) / busy, 1.0)
            t16 = serial + slow * max(chain, busy / 16)
            print(f"  16 workers (from the parts): {t16:.1f} s ({t1 / t16:.1f}x); serial "
                  f"{serial:.1f} s (imports, bags, files), tasks {slow:.2f}x as long as alone "
                  f"on two workers, longest chain {chain:.1f} s")
        tb = _montecarlo(root, args.big, 2)
        print(f"montecarlo --plants {args.big} --workers 2 (open loop): {tb:.1f} s "
              f"({tb / 60:.1f} min)")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
