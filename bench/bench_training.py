"""Speed of the neural estimators: training, pruning, and the estimator's step.

Prints: seconds to train one 6-8-1 network (all restarts) on the ``training`` run on
one core; seconds of the whole pruning procedure; microseconds per estimator step.
Usage: .venv/bin/python bench/bench_training.py [--preset clean] [--work /tmp/bench-nn]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    """Run the three measurements and print one line each."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="clean")
    ap.add_argument("--work", default="/tmp/bench-nn")
    ap.add_argument("--target", default="ms")
    args = ap.parse_args()
    torch.set_num_threads(1)

    from twomass_estimators import registry
    from twomass_estimators.neural.dataset import load_runs
    from twomass_estimators.neural.prune import PruneConfig, prune
    from twomass_estimators.neural.shipped import SHIPPED
    from twomass_estimators.neural.train import train
    from twomass_sim.trainall import simulate_bag

    bag = Path(args.work) / f"training_{args.preset}"
    if not bag.exists():
        simulate_bag("training", args.preset, bag)
    runs = load_runs([bag])
    cfg = dataclasses.replace(SHIPPED["clean"], target=args.target)
    t0 = time.perf_counter()
    model = train(runs, cfg)
    t_train = time.perf_counter() - t0
    print(f"train one {model.arch.label()} ({args.target}, {cfg.lm.restarts} restarts, "
          f"<= {cfg.lm.epochs} epochs, {model.training['samples']['train']} samples, "
          f"1 thread): {t_train:.1f} s")
    t0 = time.perf_counter()
    pruned = prune(model, runs, PruneConfig())
    t_prune = time.perf_counter() - t0
    print(f"prune it ({model.connections} -> {pruned.connections} connections, "
          f"{len(pruned.history) - 1} steps): {t_prune:.1f} s")
    rng = np.random.default_rng(0)
    w1, me = rng.normal(size=20000).tolist(), rng.normal(size=20000).tolist()
    for name in ("nn_ff", "nn_cf", "nn_ff_opt", "linear"):
        for preset in ("clean", "rig"):
            est = registry.create(name, preset=preset)
            est.reset()
            step = est.step
            wall = cpu = float("inf")
            for _ in range(5):
                # CPU time as well as wall time: on a shared machine the wall clock also
                # counts the time the process waited for a core.
                t0, c0 = time.perf_counter(), time.process_time()
                for a, b in zip(w1, me, strict=True):
                    step(a, b)
                wall = min(wall, (time.perf_counter() - t0) / len(w1))
                cpu = min(cpu, (time.process_time() - c0) / len(w1))
            print(f"step {name:9s} ({preset:5s} models): {wall * 1e6:.1f} us/sample wall, "
                  f"{cpu * 1e6:.1f} us CPU")


if __name__ == "__main__":
    main()
