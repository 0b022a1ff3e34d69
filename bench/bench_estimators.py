"""Per-sample cost of every estimator, and where the Kalman filter's time goes.

Prints the ``twomass bench estimators`` table, then the filterpy step split into
predict and update and the same filter equations written directly in numpy, which
shows how much of the filter's cost is filterpy's per-call overhead.
Run with ``.venv/bin/python bench/bench_estimators.py``.
"""

from __future__ import annotations

import time

import numpy as np

from twomass_cli.cmd_bench import bench_estimators, format_table, recorded_inputs
from twomass_estimators import registry
from twomass_estimators.observers.kalman import KalmanEstimator

SAMPLES = 5000


def _best_us(fn, n: int, repeats: int = 7) -> float:  # type: ignore[no-untyped-def]
    """Best per-call time [us] of ``fn(k)`` over k = 0..n-1."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


def kalman_breakdown(w1: np.ndarray, me: np.ndarray) -> dict[str, float]:
    """Per-sample time [us] of filterpy's predict, update, and a plain numpy filter step."""
    est = registry.create("kalman", preset="rig")
    assert isinstance(est, KalmanEstimator)
    kf = est.kf
    est.reset()
    out = {"filterpy predict": _best_us(lambda k: kf.predict(u=float(me[k])), w1.size)}
    est.reset()
    out["filterpy update"] = _best_us(lambda k: kf.update(float(w1[k])), w1.size)
    F, B, H, Q, R = kf.F, kf.B[:, 0], kf.H[0], kf.Q, float(kf.R[0, 0])
    state = {"x": np.zeros(4), "P": np.eye(4)}
    eye = np.eye(4)

    def plain(k: int) -> None:
        x = F @ state["x"] + B * me[k]
        P = F @ state["P"] @ F.T + Q
        PH = P @ H
        K = PH / (H @ PH + R)
        x = x + K * (w1[k] - H @ x)
        IKH = eye - np.outer(K, H)
        P = IKH @ P @ IKH.T + np.outer(K, K) * R  # Joseph form, as filterpy
        state["x"], state["P"] = x, 0.5 * (P + P.T)

    out["plain numpy step"] = _best_us(plain, w1.size)
    return out


def main() -> None:
    """Print the estimator table and the Kalman filter breakdown."""
    results = bench_estimators(samples=SAMPLES)
    print(format_table(results, samples=SAMPLES, preset="rig"))
    w1, me = recorded_inputs("rig", SAMPLES)
    print("\nKalman filter, per sample:")
    for what, us in kalman_breakdown(w1, me).items():
        print(f"  {what:<18} {us:7.2f} us")


if __name__ == "__main__":
    main()
