"""The linear two-mass model the observers run on (eqs. 1-3), continuous and sampled.

State, input and output order, used by the Kalman filter and the Luenberger observer::

    x = [w1, w2, ms, mL]
        w1, w2  motor and load speed                          # p.u.
        ms      shaft torque (eq. 3, no backlash)             # p.u.
        mL      load torque, a random-walk (constant) state   # p.u.
    u = me      measured motor torque                         # p.u.
    z = w1      measured motor speed                          # p.u.

Friction and backlash are not modelled: the filter sees motor friction as part of ms
and load friction as part of mL.

Timing, as the plant samples it: ``me(k)`` is the torque that drove the plant from
t_k-1 to t_k (with an ideal torque loop it was held over that period), and an encoder
speed ``w1(k)`` is the count difference over the same period, i.e. the *mean* of w1
over it, not its value at t_k. Hence one step is::

    x(k) = Ad x(k-1) + Bd u(k)          (state equation)
    z(k) = H x(k) + D u(k)              (measurement equation)

with ``H = C, D = 0`` for a point speed sensor and the exact period mean otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from twomass_common.errors import ConfigError

__all__ = ["DISCRETISATIONS", "N_X", "StateSpace", "continuous", "discretise",
           "input_weights"]

N_X = 4
X_W1, X_W2, X_MS, X_ML = range(N_X)
DISCRETISATIONS = ("zoh", "euler")


def continuous(T1: float, T2: float, Tc: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return A [4x4], B [4x1], C [1x4] of dx/dt = A x + B me, w1 = C x (eqs. 1-3)."""
    A = np.array([
        [0.0, 0.0, -1.0 / T1, 0.0],      # eq. 1: dw1/dt = (me - ms) / T1
        [0.0, 0.0, 1.0 / T2, -1.0 / T2],  # eq. 2: dw2/dt = (ms - mL) / T2
        [1.0 / Tc, -1.0 / Tc, 0.0, 0.0],  # eq. 3: dms/dt = (w1 - w2) / Tc
        [0.0, 0.0, 0.0, 0.0],             # mL: random walk, zero mean drift
    ])
    B = np.array([[1.0 / T1], [0.0], [0.0], [0.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    return A, B, C


@dataclass(frozen=True)
class StateSpace:
    """Sampled model x(k) = Ad x(k-1) + Bd u(k), z(k) = H x(k) + D u(k)."""

    Ad: np.ndarray  # [4, 4]
    Bd: np.ndarray  # [4, 1]
    H: np.ndarray  # [1, 4]
    D: float
    Ts: float  # s
    method: str
    mean_speed: bool

    def observable(self) -> bool:
        """Whether w1 alone determines the whole state (rank of the observability matrix)."""
        O = np.vstack([self.H @ np.linalg.matrix_power(self.Ad, i) for i in range(N_X)])
        return bool(np.linalg.matrix_rank(O) == N_X)


def _zoh_integrals(A: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return e^{A Ts}, G1 = int_0^Ts e^{A s} ds and G2 = int_0^Ts int_0^t e^{A s} ds dt."""
    n = A.shape[0]
    # Van Loan: the exponential of a block-nilpotent augmentation holds both integrals.
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n] = A
    M[:n, n:2 * n] = np.eye(n)
    M[n:2 * n, 2 * n:] = np.eye(n)
    E = expm(M * Ts)
    return E[:n, :n], E[:n, n:2 * n], E[:n, 2 * n:]


def discretise(T1: float, T2: float, Tc: float, Ts: float, *, method: str = "zoh",
               mean_speed: bool = False) -> StateSpace:
    """Sample the model at Ts: exact zero-order hold (``zoh``) or forward ``euler``.

    ``mean_speed`` makes the output the mean of w1 over the period (an encoder count
    difference) instead of w1 at t_k; that mean is always computed exactly.
    """
    if method not in DISCRETISATIONS:
        raise ConfigError(f"discretisation {method!r}: expected one of "
                          f"{', '.join(DISCRETISATIONS)}")
    for name, v in (("T1", T1), ("T2", T2), ("Tc", Tc), ("Ts", Ts)):
        if not (math.isfinite(v) and v > 0.0):
            raise ConfigError(f"model parameter {name} = {v}: expected a number > 0 s")
    A, B, C = continuous(T1, T2, Tc)
    Phi, G1, G2 = _zoh_integrals(A, Ts)
    if method == "zoh":
        Ad, Bd = Phi, G1 @ B
    else:
        Ad, Bd = np.eye(N_X) + A * Ts, B * Ts
    if not mean_speed:
        return StateSpace(Ad, Bd, C.copy(), 0.0, Ts, method, False)
    # Mean over the period from x(k-1): (G1 x(k-1) + G2 B u) / Ts; eliminate x(k-1)
    # with x(k-1) = Ad^-1 (x(k) - Bd u), so the filter updates x(k) directly.
    Ad_inv = np.linalg.inv(Ad)
    H = C @ G1 @ Ad_inv / Ts
    D = float((C @ (G2 @ B - G1 @ Ad_inv @ Bd))[0, 0] / Ts)
    return StateSpace(Ad, Bd, H, D, Ts, method, True)


def input_weights(Tm: float, Ts: float) -> tuple[float, float]:
    """Weights (a0, a1) so that a0 me(k) + a1 me(k-1) is the mean torque over the period.

    With a first-order torque loop of time constant Tm [s], the torque moves from
    me(k-1) towards me_ref during the period and ends at me(k); its mean over the
    period is what a held input must equal. Tm = 0 gives (1, 0).
    """
    if Tm <= 0.0:
        return 1.0, 0.0
    a = math.exp(-Ts / Tm)
    beta = Tm / Ts * (1.0 - a)  # mean of e^{-t/Tm} over the period
    # me_ref = (me(k) - a me(k-1)) / (1 - a); mean = (1 - beta) me_ref + beta me(k-1).
    a0 = (1.0 - beta) / (1.0 - a)
    return a0, 1.0 - a0
