"""What every estimator offers, whatever its kind (network, Kalman filter, observer).

Missed samples: a caller that delivers no sample for n periods (a real-time run whose
plant was late, or ``simulate --drop-samples``) tells the estimator so before its next
``step``. An estimator with a ``bridge(n)`` method steps through the gap itself (the
observers predict with the held input, the networks fill their input windows); for
one without it, ``Stepper`` does the generic thing (steps the held sample, or
re-initialises past ``MAX_GAP``). ``Stepper`` is that one place, used by the offline
loop and the estimator node alike. ``valid`` says whether the newest estimate may be
fed back: false from a re-initialisation until the estimator has settled again. A run
without gaps never bridges, so nothing changes there.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["MAX_GAP", "SETTLE", "Estimator", "GapStepper", "Stepper", "run_open_loop",
           "run_through_gaps"]

# Missed periods an estimator bridges at most (50 ms at 1 kHz): a longer gap re-initialises.
MAX_GAP = 50
# Samples after a re-initialisation before the estimate is valid again (the Laguerre
# filters' memory, ~30 ms, and the observers' settling both fit in it).
SETTLE = 40


@runtime_checkable
class Estimator(Protocol):
    """Estimates (w2, ms) at sample k from the measured w1(k) and me(k) and its history.

    Optional members (``Stepper`` supplies them for plug-ins that lack them):
    ``bridge(n) -> bool``: n periods were missed before the next sample; True if the
    estimator stepped through them, False if it re-initialised. ``valid: bool``:
    whether the newest estimate may be fed back.
    """

    name: str
    # Nonzero weights of a network; None for estimators that are not networks.
    connections: int | None

    def reset(self) -> None:
        """Forget the history: the next step is sample 0 of a new run."""

    def step(self, w1: float, me: float) -> tuple[float, float]:
        """Return (w2_hat, ms_hat) [p.u.] for this sample; defined from sample 0 on."""
        ...


class GapStepper:
    """Held-sample gap handling and settling count, for estimators that lack their own."""

    def __init__(self, max_gap: int = MAX_GAP, settle: int = SETTLE) -> None:
        """Bridge gaps up to ``max_gap`` periods; ``settle`` samples after a re-start."""
        self.max_gap = max_gap
        self.settle = settle
        self.unsettled = 0  # samples still to go before the estimate is valid again
        self.held: tuple[float, float] | None = None  # last finite (w1, me) stepped on

    def start(self) -> None:
        """A reset at the start of a run: valid at once, as without gaps."""
        self.unsettled = 0
        self.held = None

    def long(self, n: int) -> bool:
        """Whether a gap of n periods is too long to bridge (then: not valid, settling)."""
        if n > self.max_gap or self.held is None:
            self.unsettled = self.settle
            return True
        return False

    def stepped(self, w1: float, me: float) -> None:
        """Count one delivered sample towards settling; keep it as the held sample."""
        if self.unsettled:
            self.unsettled -= 1
        if math.isfinite(w1) and math.isfinite(me):  # NaN never becomes the held sample
            self.held = (w1, me)

    @property
    def valid(self) -> bool:
        """Settled: the estimate may be fed back."""
        return self.unsettled == 0


class Stepper:
    """Steps an estimator on the samples it is given, gaps included: the one place that
    supplies ``bridge`` and ``valid`` for estimators (plug-ins) that lack them."""

    def __init__(self, est: Estimator) -> None:
        """Wrap ``est``; its own ``bridge`` and ``valid`` are used where it has them."""
        self.est = est
        own = getattr(est, "bridge", None)
        self._own = own if callable(own) else None
        self._gaps = GapStepper()

    def reset(self) -> None:
        """A new run: the estimator's reset; valid from its first sample on."""
        self.est.reset()
        self._gaps.start()

    def bridge(self, n: int) -> bool:
        """n >= 1 periods were missed before the next sample; True if bridged.

        The estimator's own ``bridge(n)`` where it has one; else the held sample is
        stepped n times (its estimates discarded), or, past ``MAX_GAP``, the estimator
        is reset and not valid for ``SETTLE`` samples.
        """
        if n <= 0:
            return True
        if self._own is not None:
            return bool(self._own(n))
        g = self._gaps
        if g.long(n):
            self.est.reset()
            g.held = None
            return False
        assert g.held is not None
        w1, me = g.held
        for _ in range(n):
            self.est.step(w1, me)
        return True

    def step(self, w1: float, me: float, missed: int = 0) -> tuple[float, float, bool]:
        """(w2_hat, ms_hat, valid) of this sample, ``missed`` periods after the last one."""
        if missed > 0:
            self.bridge(missed)
        w2, ms = self.est.step(w1, me)
        if self._own is None:
            self._gaps.stepped(w1, me)
        return w2, ms, self.valid

    @property
    def valid(self) -> bool:
        """Whether the newest estimate may be fed back."""
        v = getattr(self.est, "valid", None)
        if v is not None:
            return bool(v)
        return self._gaps.valid


def run_open_loop(est: Estimator, w1: np.ndarray, me: np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """Feed a recorded run through an estimator sample by sample, as the node does."""
    est.reset()
    n = len(w1)
    w2_hat = np.empty(n)
    ms_hat = np.empty(n)
    step = est.step
    for k in range(n):
        w2_hat[k], ms_hat[k] = step(float(w1[k]), float(me[k]))
    return w2_hat, ms_hat


def run_through_gaps(est: Estimator, w1: np.ndarray, me: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Feed a recorded run with missing samples (NaN) through ``est`` as the node does:
    a run of missing samples is a gap, told to the estimator before the next one.

    Returns (w2_hat, ms_hat, valid): NaN and False where no sample was delivered.
    """
    s = Stepper(est)
    s.reset()
    n = len(w1)
    w2_hat = np.full(n, np.nan)
    ms_hat = np.full(n, np.nan)
    valid = np.zeros(n, dtype=bool)
    missed = 0
    for k in range(n):
        a, b = float(w1[k]), float(me[k])
        if not (math.isfinite(a) and math.isfinite(b)):
            missed += 1
            continue
        w2_hat[k], ms_hat[k], valid[k] = s.step(a, b, missed)
        missed = 0
    return w2_hat, ms_hat, valid

