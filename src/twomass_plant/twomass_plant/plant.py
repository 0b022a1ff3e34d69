"""The sampled plant: state, encoders and torque-sensor noise around the C kernel."""

from __future__ import annotations

import ctypes
from typing import NamedTuple

import numpy as np

from twomass_plant import dynamics
from twomass_plant.kernels import LIB, plant_struct, ptr
from twomass_plant.params import PlantParams

__all__ = ["NOISE_BLOCK", "Measurement", "Plant", "noise_sequence"]

# The torque noise is drawn in blocks of this many samples, so that the plant node
# (one sample at a time) and the offline simulator (a whole run) draw the same numbers.
NOISE_BLOCK = 1000


def noise_sequence(params: PlantParams, n: int) -> np.ndarray:
    """Return the first ``n`` samples of the measured-torque noise of a plant [p.u.]."""
    rng = np.random.default_rng(params.seed)
    blocks = -(-n // NOISE_BLOCK)
    out = np.concatenate([rng.standard_normal(NOISE_BLOCK) for _ in range(max(blocks, 1))])
    return out[:n] * params.me_noise


class Measurement(NamedTuple):
    """What the drive's sensors report at one sample."""

    w1: float  # p.u., from the motor encoder
    w2: float  # p.u., from the load encoder
    me: float  # p.u., from the motor current


class Plant:
    """Two-mass plant sampled at Ts: read ``outputs`` at t_k, then ``advance`` to t_k+1."""

    def __init__(self, params: PlantParams, x0: np.ndarray | None = None) -> None:
        """Start at rest (or at ``x0``) at sample 0."""
        self.params = params
        self._p = plant_struct(params)
        self.x = np.zeros(dynamics.N_STATE) if x0 is None else np.array(x0, dtype=float)
        self.k = 0
        self._counts = np.array(
            [dynamics.encoder_count(self.x[dynamics.X_TH1], float(params.ppr)),
             dynamics.encoder_count(self.x[dynamics.X_TH2], float(params.ppr))]
        )
        self._rng = np.random.default_rng(params.seed)
        self._noise = np.empty(0)
        self._block = -1
        self.meas = np.zeros(3)
        self.state = np.zeros(6)
        # The arrays live as long as the plant and are only changed in place, so their
        # pointers are taken once: the per-sample path is then one C call each way.
        self._ptrs = (ptr(self.x), ptr(self._counts), ctypes.pointer(self._p), ptr(self.meas),
                      ptr(self.state))

    def _noise_at(self, k: int) -> float:
        block, j = divmod(k, NOISE_BLOCK)
        while self._block < block:  # blocks are drawn in order, as noise_sequence does
            self._noise = self._rng.standard_normal(NOISE_BLOCK)
            self._block += 1
        return float(self._noise[j]) * self.params.me_noise

    def outputs(self, mL_active: float = 0.0, mL_passive: float = 0.0) -> Measurement:
        """Sample the sensors at t_k; the true state is left in ``self.state``."""
        x, counts, p, meas, state = self._ptrs
        LIB.tm_outputs(x, counts, mL_active, mL_passive, self._noise_at(self.k), p, meas, state)
        return Measurement(float(self.meas[0]), float(self.meas[1]), float(self.meas[2]))

    def advance(self, me_ref: float, mL_active: float = 0.0, mL_passive: float = 0.0) -> None:
        """Apply ``me_ref`` (held over the period) and integrate to the next sample."""
        LIB.tm_advance(self._ptrs[0], me_ref, mL_active, mL_passive, self._ptrs[2])
        self.k += 1
