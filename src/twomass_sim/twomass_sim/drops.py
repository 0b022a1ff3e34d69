"""``--drop-samples SPEC``: gaps of missed samples, reproducible offline.

SPEC is a comma-separated list of ``T:MS``: from the sample at T [s] on, MS [ms] of
samples reach neither the estimators nor the controller, as when a real-time run's
plant is late (``loop.run_loop``'s ``drops``).
"""

from __future__ import annotations

import math

import numpy as np

from twomass_common.errors import ConfigError

__all__ = ["drop_mask", "parse_drops"]


def parse_drops(spec: str) -> list[tuple[float, float]]:
    """The (t [s], length [ms]) pairs of SPEC; a ConfigError names what was expected."""
    out: list[tuple[float, float]] = []
    for part in (p.strip() for p in spec.split(",")):
        t_s, sep, ms_s = part.partition(":")
        try:
            t, ms = float(t_s), float(ms_s)
        except ValueError:
            t = ms = math.nan
        if not sep or not (math.isfinite(t) and math.isfinite(ms)) or t < 0 or ms <= 0:
            raise ConfigError(f"--drop-samples {spec!r}: expected T:MS[,T:MS...], a time "
                              f"T >= 0 in s and a length MS > 0 in ms (e.g. 0.163:2,1.0:21), "
                              f"not {part!r}")
        out.append((t, ms))
    return out


def drop_mask(gaps: list[tuple[float, float]], n: int, Ts: float) -> np.ndarray:
    """[n] bool: True at the samples the gaps drop (round(length / Ts) from round(t / Ts))."""
    mask = np.zeros(n, dtype=bool)
    for t, ms in gaps:
        k0 = int(round(t / Ts))
        length = max(1, int(round(ms * 1e-3 / Ts)))
        mask[max(k0, 1):min(k0 + length, n)] = True  # sample 0 always starts the run
    return mask
