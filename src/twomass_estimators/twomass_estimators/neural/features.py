"""Input designs: how the network's input vector (eq. 10) is built from measured w1 and me.

Eq. 10 is computed in one place, ``InputStream.push``: sample k's input vector from
w1(k), me(k) and their history. Every finite-window design is a linear map ``matrix``
of the raw history window of the last ``L`` samples of ``[w1, me]``; the estimator
folds that map into the first layer of eq. 11 and runs ``push_raw``. Training builds
a whole run's rows with ``InputDesign.features``, which runs the same stream, so
training and inference cannot disagree. Numpy only.

- ``raw``: w1(k), w1(k-1), ..., w1(k-n+1), the same for me (eq. 10 with n = 3).
- ``diff``: backward differences of order 0..n-1 of the same samples; the same
  information as ``raw``, better conditioned for training.
- ``block > 1``: the samples above are block means over ``block`` samples each (a mean
  of quantised speeds is a difference of encoder positions, so it is far less
  quantised), which widens the window without adding inputs.
- ``laguerre``: the first ``window`` discrete Laguerre filters of each signal, pole
  ``pole`` (l_0 = sqrt(1-a^2) / (1 - a z^-1), l_j = l_(j-1) (z^-1 - a) / (1 - a z^-1)):
  an orthonormal basis that summarises a long history (tens of ms) in a few inputs at
  ``2 window`` multiply-adds per sample, recursively. Not a finite window.
- ``observer``: the ``laguerre`` inputs and the estimate [w1, w2, ms, mL] of a
  steady-state Kalman filter of the same two signals (``observer.ObserverSpec``), both
  one linear recursion, run as one product per sample (``nn_plus``).

``InputDesign()`` is the one default design (eq. 10's three samples per signal, as
differences); training settings and the CLI take their defaults from it.
Samples before the run are taken equal to sample 0, in training and in the node alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from twomass_common.errors import ModelFileError
from twomass_common.loading import shorten
from twomass_estimators.neural.observer import ObserverSpec

__all__ = ["FORMS", "SIGNALS", "InputDesign", "InputStream"]

FORMS = ("raw", "diff", "laguerre", "observer")
# Forms whose inputs are recursive filter states rather than a finite window.
RECURSIVE = ("laguerre", "observer")
# The observer's estimate, in the order of its state (observers/model.py).
OBSERVER_NAMES = ("w1", "w2", "ms", "mL")
# Measured signals an estimator may use, in this order (never the plant's true state).
SIGNALS = ("w1", "me")


@dataclass(frozen=True)
class InputDesign:
    """Which delayed samples of measured w1 and me form the input vector."""

    # The defaults here are the only ones: ``train.TrainConfig`` and the CLI inherit them.
    window: int = 3  # samples (or blocks) per signal; eq. 10 uses 3
    form: str = "diff"  # raw samples, their backward differences, or Laguerre filters
    block: int = 1  # samples per block mean; 1 = single samples
    pole: float = 0.0  # Laguerre pole a, 0 < a < 1 (laguerre and observer forms)
    observer: ObserverSpec | None = None  # the filter of the observer form (only there)

    def __post_init__(self) -> None:
        """Reject designs that cannot be built."""
        if not (1 <= self.window <= 64):
            raise ModelFileError(f"input window = {self.window}: expected 1..64 samples")
        if self.form not in FORMS:
            raise ModelFileError(f"input form = {shorten(self.form)}: expected one of "
                                 f"{', '.join(FORMS)}")
        if not (1 <= self.block <= 64):
            raise ModelFileError(f"input block = {self.block}: expected 1..64 samples")
        if self.form in RECURSIVE and not (0.0 < self.pole < 1.0):
            raise ModelFileError(f"Laguerre pole = {self.pole}: expected 0 < a < 1")
        if (self.form == "observer") != (self.observer is not None):
            raise ModelFileError(f"input form {self.form}: expected observer settings "
                                 "with the observer form, and only with it")

    @property
    def n_inputs(self) -> int:
        """Length of the input vector."""
        extra = (len(OBSERVER_NAMES) * self.observer.n_filters
                 if self.observer is not None else 0)
        return self.window * len(SIGNALS) + extra

    @property
    def history(self) -> int:
        """Samples of history L a finite-window design reads, the current one included."""
        return 1 if self.form in RECURSIVE else self.window * self.block

    def names(self) -> list[str]:
        """Readable input names, e.g. ``w1(k-1)`` or ``d2 me``."""
        out = []
        for s in SIGNALS:
            for j in range(self.window):
                if self.form in RECURSIVE:
                    out.append(f"lag{j} {s}")
                    continue
                base = f"{s}(k-{j})" if j else f"{s}(k)"
                if self.block > 1:
                    base = f"mean{self.block} {s}[{j}]"
                out.append(base if self.form == "raw" else f"d{j} {s}" +
                           (f"/{self.block}" if self.block > 1 else ""))
        if self.observer is not None:
            for f in self.observer.T2_factors:
                kf = "kf" if f == 1.0 else f"kf(T2x{f:g})"
                out += [f"{kf} {x}" for x in OBSERVER_NAMES]
        return out

    def label(self) -> str:
        """Short text such as ``raw3`` or ``diff3x8`` for tables."""
        if self.form in RECURSIVE:
            return f"lag{self.window}@{self.pole:g}" + ("+kf" if self.observer else "")
        return f"{self.form}{self.window}" + (f"x{self.block}" if self.block > 1 else "")

    def to_dict(self) -> dict[str, Any]:
        """Plain form kept in the model file."""
        out: dict[str, Any] = {"window": self.window, "form": self.form,
                               "block": self.block, "pole": self.pole,
                               "signals": list(SIGNALS)}
        if self.observer is not None:
            out["observer"] = self.observer.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str) -> InputDesign:
        """Rebuild from a model file's ``inputs`` section."""
        if not isinstance(data, Mapping):
            raise ModelFileError(f"{where}: 'inputs' must be a mapping")
        sig = data.get("signals", list(SIGNALS))
        if list(sig) != list(SIGNALS):
            raise ModelFileError(f"{where}: inputs.signals = {shorten(sig)}: expected "
                                 f"{list(SIGNALS)}")
        form = str(data.get("form", "raw"))
        observer = (ObserverSpec.from_dict(data.get("observer"), where)
                    if form == "observer" else None)
        try:
            return cls(int(data["window"]), form, int(data.get("block", 1)),
                       float(data.get("pole", 0.0)), observer)
        except KeyError as exc:
            raise ModelFileError(f"{where}: inputs lacks {shorten(exc.args[0])}") from None
        except (TypeError, ValueError):
            raise ModelFileError(f"{where}: inputs.window and inputs.block must be "
                                 "integers") from None
        except ModelFileError as exc:
            raise ModelFileError(f"{where}: {exc}") from None

    def matrix(self) -> np.ndarray:
        """F [n_inputs, 2 L]: inputs = F @ history, history = [w1 oldest..newest, me ...]."""
        if self.form in RECURSIVE:
            raise ValueError("a Laguerre design has no finite window matrix")
        # Eq. 10 (and its difference and block-mean forms) as a matrix on the history.
        n, b, L = self.window, self.block, self.history
        # Rows of A pick the block means, newest block first, from a chronological window.
        A = np.zeros((n, L))
        for j in range(n):
            end = L - j * b  # exclusive end index of block j in the chronological window
            A[j, end - b:end] = 1.0 / b
        if self.form == "diff":
            # Row j: j-th backward difference, sum_i (-1)^i C(j, i) x[k - i].
            D = np.zeros((n, n))
            for j in range(n):
                c = 1.0
                for i in range(j + 1):
                    D[j, i] = c * (-1) ** i
                    c = c * (j - i) / (i + 1)
            A = D @ A
        F = np.zeros((2 * n, 2 * L))
        F[:n, :L] = A
        F[n:, L:] = A
        return F

    def laguerre(self) -> tuple[np.ndarray, np.ndarray]:
        """(A [n, n], B [n]) of one signal's Laguerre state l(k) = A l(k-1) + B x(k)."""
        n, a = self.window, self.pole
        c = np.sqrt(1.0 - a * a)
        A = np.zeros((n, n))
        B = np.zeros(n)
        # l_0(k) = a l_0(k-1) + c x(k); l_j(k) = a l_j(k-1) + l_(j-1)(k-1) - a l_(j-1)(k)
        B[0] = c
        A[0, 0] = a
        for j in range(1, n):
            A[j] = -a * A[j - 1]
            A[j, j] += a
            A[j, j - 1] += 1.0
            B[j] = -a * B[j - 1]
        return A, B

    def features(self, w1: np.ndarray, me: np.ndarray) -> np.ndarray:
        """Input rows X [N, n_inputs] of a whole run: ``InputStream.push`` at every sample."""
        w1 = np.asarray(w1, dtype=float)
        me = np.asarray(me, dtype=float)
        if w1.shape != me.shape or w1.ndim != 1:
            raise ValueError(f"w1 {w1.shape} and me {me.shape}: expected two 1-D runs "
                             "of one length")
        stream = InputStream(self)
        X = np.empty((w1.size, self.n_inputs))
        push = stream.push
        for k, (a, b) in enumerate(zip(w1.tolist(), me.tolist(), strict=True)):
            X[k] = push(a, b)
        return X


class InputStream:
    """The input vector sample by sample, for the estimator node (numpy, no allocation)."""

    def __init__(self, design: InputDesign) -> None:
        """Prepare the history buffer or the Laguerre state of ``design``."""
        self.design = design
        self._lag = design.form in RECURSIVE
        self._obs = design.observer
        n = design.window
        if self._lag:
            A, B = design.laguerre()
            # Both signals at once: state s = [l(w1), l(me)], s(k) = As s(k-1) + Bs u(k).
            self._A = np.zeros((2 * n, 2 * n))
            self._A[:n, :n] = A
            self._A[n:, n:] = A
            self._B = np.zeros((2 * n, 2))
            self._B[:n, 0] = B
            self._B[n:, 1] = B
            # Steady state of a constant input: what "held at sample 0" means here.
            self._S0 = np.linalg.solve(np.eye(2 * n) - self._A, self._B)
            # One product per sample: s(k) = [As Bs] @ [s(k-1), u(k)].
            self._AB = np.hstack([self._A, self._B])
            self._su = np.zeros(2 * n + 2)
            self._n2 = 2 * n
            if self._obs is not None:
                self._observer(self._obs)
        else:
            L = design.history
            self._L = L
            self._F = design.matrix()
            # Doubled ring buffer: the last L samples are always one contiguous slice.
            self._buf = np.zeros((2, 2 * L))
        self._p = 0
        self._fresh = True

    def _observer(self, spec: ObserverSpec) -> None:
        """Append the observer's recursion to the Laguerre banks' (``observer.py``).

        Raw state r = [l(w1), l(me), x_hat (4), me(k-1)], inputs [w1, me, friction]:
        r(k) = AB @ [r(k-1), w1(k), me(k), mf1(w1_hat(k-1))], one product per sample.
        """
        n2 = self._n2
        nf = spec.n_filters
        ip = n2 + 4 * nf  # where me(k-1) sits in r, after every filter's x_hat
        nr = ip + 1
        AB = np.zeros((nr, nr + 3))
        AB[:n2, :n2] = self._A
        AB[:n2, nr:nr + 2] = self._B
        for i, m in enumerate(spec.matrices()):
            a, b = n2 + 4 * i, n2 + 4 * i + 4
            AB[a:b, a:b] = m.Aoo
            AB[a:b, ip] = m.a1 * m.bu  # me(k-1)
            AB[a:b, nr] = m.K  # w1(k)
            AB[a:b, nr + 1] = m.a0 * m.bu  # me(k)
            # Motor friction, compensated in the input; at the first filter's w1 estimate
            # for all (their w1 estimates agree to a fraction of a count).
            AB[a:b, nr + 2] = -m.bu
        AB[ip, nr + 1] = 1.0  # me(k) becomes me(k-1)
        self._nf = nf
        self._AB = AB
        self._su = np.zeros(nr + 3)
        self._nr = nr
        self._fr = (spec.mf1_c, spec.mf1_v, spec.w_stick)
        self._friction = spec.friction

    def reset(self) -> None:
        """Forget the history: the next sample is sample 0."""
        self._fresh = True

    @property
    def lift(self) -> np.ndarray:
        """Matrix G with inputs = G @ ``push_raw(...)`` (F, or the identity for Laguerre)."""
        if self._obs is not None:
            d = self.design.n_inputs
            return np.eye(d, d + 1)  # me(k-1) is state, not input
        return np.eye(2 * self.design.window) if self._lag else self._F

    def push(self, w1: float, me: float) -> np.ndarray:
        """Add sample k and return its input vector (a view: copy it to keep it)."""
        # Eq. 10: the input vector of sample k from w1, me and their history.
        r = self.push_raw(w1, me)
        if self._obs is not None:
            return r[:-1]
        return r if self._lag else self._F @ r

    def _push_observer(self, w1: float, me: float) -> np.ndarray:
        su, nr, n2 = self._su, self._nr, self._n2
        if self._fresh:
            self._fresh = False
            # As kalman's start: the drive in steady state at the first sample, w2 = w1,
            # ms = mL = me less the motor friction, the torque before equal to me.
            su[:n2] = self._S0 @ np.array([w1, me])
            ms0 = me - self._friction(w1)
            su[n2:nr - 1] = (w1, w1, ms0, ms0) * self._nf
            su[nr - 1] = me
        su[nr] = w1
        su[nr + 1] = me
        c, v, ws = self._fr
        x1 = su[n2]
        su[nr + 2] = c * math.tanh(x1 / ws) + v * x1
        s = self._AB @ su
        su[:nr] = s
        return s

    def push_raw(self, w1: float, me: float) -> np.ndarray:
        """Add sample k; return the history window (or Laguerre state) the inputs map from."""
        if self._obs is not None:
            return self._push_observer(w1, me)
        if self._lag:
            su, n2 = self._su, self._n2
            su[n2] = w1
            su[n2 + 1] = me
            if self._fresh:
                self._fresh = False
                s = self._S0 @ su[n2:]
            else:
                s = self._AB @ su
            su[:n2] = s
            return s
        L = self._L
        buf = self._buf
        if self._fresh:
            self._fresh = False
            buf[0, :] = w1
            buf[1, :] = me
            self._p = 0
        else:
            p = self._p = (self._p + 1) % L
            buf[0, p] = buf[0, p + L] = w1
            buf[1, p] = buf[1, p + L] = me
        p = self._p
        # Oldest first: slots p+1 .. p+L hold samples k-L+1 .. k.
        return buf[:, p + 1:p + L + 1].ravel()

