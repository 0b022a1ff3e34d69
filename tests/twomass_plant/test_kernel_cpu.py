"""The plant kernel gives the same bits on every x86-64 CPU.

The kernels are built with -ffp-contract=off and without fast-math, so the compiler's
arithmetic does not depend on the CPU. The one libm function the plant needed, tanh (the
smooth sign of friction and of the passive load), does: glibc binds its expm1 to an FMA or
a plain variant at load time. The kernel has its own tanh from + - * / instead.
``make test`` reruns the ``pinned`` tests with glibc's FMA and AVX2 variants and numpy's
AVX2 and AVX-512 kernels switched off, which is how this file proves the claim here.
"""

from __future__ import annotations

import hashlib
import math
from decimal import Decimal, localcontext

import numpy as np
import pytest

from twomass_control.controller import SpeedController
from twomass_plant.kernels import LIB
from twomass_plant.plant import Plant
from twomass_sim.loop import run_loop
from twomass_sim.runconfig import resolve

# sha256 of [state; meas; command] of the fused C closed loop (plant and controller
# kernels only) on each (scenario, feedback), rig preset, as first computed.
FUSED_SHA256 = {
    ("closed_loop", "true"): "a5f3af53fb95ff37",
    ("closed_loop", "none"): "b8b48c173f678db3",
    ("testing", "true"): "b07c0cc973c908f0",
}


def _tanh(x: float) -> float:
    """The kernel's tanh, through the passive load torque mLp tanh(w2 / w_stick)."""
    return float(LIB.tm_load_torque(x, 0.0, 1.0, 1.0))


def _exact_tanh(x: float) -> Decimal:
    """tanh x to 40 digits."""
    with localcontext() as ctx:
        ctx.prec = 40
        e = (Decimal(x) * 2).exp()
        return (e - 1) / (e + 1)


def test_kernel_tanh_is_within_4_ulp() -> None:
    """Over ten decades of argument, the kernel's tanh is within 4 ulp of tanh, and odd."""
    rng = np.random.default_rng(4)
    x = rng.uniform(0.0, 21.0, 20000) * 10.0 ** rng.uniform(-10.0, 0.0, 20000)
    for v in map(float, x):
        got, exact = _tanh(v), _exact_tanh(v)
        assert abs(Decimal(got) - exact) <= 4 * Decimal(math.ulp(float(exact))), v
        assert _tanh(-v) == -got


def test_kernel_tanh_saturates_and_passes_nan() -> None:
    """tanh is exactly +-1 from 20 on, 0 at 0, and NaN stays NaN."""
    assert _tanh(20.0) == 1.0 and _tanh(-1e300) == -1.0 and _tanh(math.inf) == 1.0
    assert _tanh(0.0) == 0.0
    assert math.isnan(_tanh(math.nan))


@pytest.mark.pinned
@pytest.mark.parametrize(("scenario", "feedback"), sorted(FUSED_SHA256))
def test_fused_closed_loop_is_the_same_on_every_cpu(scenario: str, feedback: str) -> None:
    """The C closed loop repeats the samples first computed, to the bit."""
    cfg = resolve(scenario=scenario, plant="rig", feedback=feedback)
    w_ref, mLa, mLp = cfg.scenario.samples(cfg.plant.Ts)
    r = run_loop(Plant(cfg.plant), SpeedController(cfg.controller, feedbacks=cfg.feedbacks),
                 w_ref, mLa, mLp, feedback=feedback, estimators=[])
    h = hashlib.sha256()
    for a in (r.state, r.meas, r.command):
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    assert h.hexdigest()[:16] == FUSED_SHA256[(scenario, feedback)]
