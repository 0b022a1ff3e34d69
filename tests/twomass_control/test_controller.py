"""Gains of eqs. 5-8, pole placement, limit, anti-windup and the checks of the design targets."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from twomass_common.config import override
from twomass_common.errors import ConfigError
from twomass_control.controller import ControllerParams, SpeedController, gains


@pytest.mark.parametrize(("w0", "xi", "expected"), [
    (40.0, 0.7, (19.20, 274.29, 0.4997, 0.1842)),
    (45.0, 1.0, (39.05, 439.35, 3.3440, -0.0644)),
])
def test_gains_match_worked_values(w0: float, xi: float, expected: tuple[float, ...]) -> None:
    """Eqs. 5-8 give the worked values of control-design.md: T1 = T2 = 0.203 s, Tc = 2.6 ms."""
    g = gains(ControllerParams(w0=w0, xi=xi))
    assert g.KP == pytest.approx(expected[0], abs=0.01)
    assert g.KI == pytest.approx(expected[1], abs=0.01)
    assert g.k1 == pytest.approx(expected[2], abs=1e-3)
    assert g.k2 == pytest.approx(expected[3], abs=1e-3)


def closed_loop_matrix(c: ControllerParams) -> np.ndarray:
    """Continuous closed loop of the linear plant, state [w1, w2, ms, x_I]."""
    g = gains(c)
    T1, T2, Tc = c.T1, c.T2, c.Tc
    # me = KP e + x_I - k1 ms with e = w_ref - w1 - k2 (w1 - w2), w_ref = 0.
    e = np.array([-(1 + g.k2), g.k2, 0.0, 0.0])
    me = g.KP * e + np.array([0.0, 0.0, -g.k1, 1.0])
    return np.vstack([
        (me - np.array([0.0, 0.0, 1.0, 0.0])) / T1,  # eq. 1
        np.array([0.0, 0.0, 1.0, 0.0]) / T2,  # eq. 2
        np.array([1.0, -1.0, 0.0, 0.0]) / Tc,  # eq. 3
        g.KI * e,  # integrator of the PI (eq. 9)
    ])


@pytest.mark.parametrize(("w0", "xi"), [(40.0, 0.7), (45.0, 1.0), (30.0, 0.5)])
def test_poles_are_the_double_pair(w0: float, xi: float) -> None:
    """All four closed-loop poles are roots of (s^2 + 2 xi w0 s + w0^2)^2."""
    poles = np.linalg.eigvals(closed_loop_matrix(ControllerParams(w0=w0, xi=xi)))
    target = np.roots(np.polymul([1, 2 * xi * w0, w0**2], [1, 2 * xi * w0, w0**2]))
    assert np.allclose(np.sort_complex(poles), np.sort_complex(target), atol=0.05 * w0)
    assert np.allclose(np.poly(poles), np.poly(target), rtol=1e-6)


def test_classical_pi_has_no_feedbacks() -> None:
    """feedbacks=False keeps KP, KI and sets k1 = k2 = 0 (the paper's Fig. 1 baseline)."""
    c = ControllerParams()
    a, b = gains(c), gains(c, feedbacks=False)
    assert (b.KP, b.KI, b.k1, b.k2) == (a.KP, a.KI, 0.0, 0.0)


def test_output_limited_and_integrator_bounded_at_the_limit() -> None:
    """A sustained error keeps me_ref at the limit while the integrator stays bounded."""
    ctrl = SpeedController(ControllerParams(me_max=1.0))
    out = [ctrl.step(1.0, 0.0, 0.0, 0.0) for _ in range(20000)]
    assert max(abs(u) for u in out) == pytest.approx(1.0)
    g = ctrl.gains
    # Back-calculation settles where KI e = (u - u_sat)/Tt, i.e. x_I = u_sat - KP e (1 - Tt KI/KP).
    assert abs(ctrl.integ[0]) < 2.0 * (1.0 + g.KP)
    first = ctrl.integ[0]
    for _ in range(20000):
        ctrl.step(1.0, 0.0, 0.0, 0.0)
    assert ctrl.integ[0] == pytest.approx(first, abs=1e-6)


def test_without_anti_windup_the_integrator_would_grow() -> None:
    """The bound above is the anti-windup's doing: a huge tracking time lets it wind up."""
    ctrl = SpeedController(ControllerParams(me_max=1.0, Tt=1e9))
    for _ in range(20000):
        ctrl.step(1.0, 0.0, 0.0, 0.0)
    assert ctrl.integ[0] > 1000.0


def test_recovers_quickly_after_saturation() -> None:
    """After a long saturation the output leaves the limit as soon as the error reverses."""
    ctrl = SpeedController(ControllerParams(me_max=1.0))
    for _ in range(5000):
        ctrl.step(1.0, 0.0, 0.0, 0.0)
    after = [ctrl.step(-0.01, 0.0, 0.0, 0.0) for _ in range(50)]
    assert after[-1] < 1.0


def test_rebuilt_controller_carries_the_integrator_on() -> None:
    """Assigning ``integ`` (as the node does on new gains) sets what the kernel integrates."""
    old = SpeedController(ControllerParams())
    for _ in range(100):
        old.step(0.1, 0.0, 0.0, 0.0)
    new = SpeedController(ControllerParams(w0=30.0))
    new.integ = old.integ
    ref = SpeedController(ControllerParams(w0=30.0))
    ref.integ[0] = old.integ[0]
    assert new.integ[0] == old.integ[0] != 0.0
    assert new.step(0.1, 0.0, 0.0, 0.0) == ref.step(0.1, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(("values", "message"), [
    ({"w0": "inf"}, r"^parameter 'controller.w0' = inf 1/s: expected a finite number$"),
    ({"xi": "inf"}, r"^parameter 'controller.xi' = inf: expected a finite number$"),
    ({"T1": "inf"}, r"^parameter 'controller.T1' = inf s: expected a finite number$"),
    ({"Tt": "inf"}, r"^parameter 'controller.Tt' = inf s: expected a finite number$"),
    ({"w0": "-inf"}, r"^parameter 'controller.w0' = -inf 1/s: expected > 0.0 1/s$"),
    ({"Tt": 1e-320}, r"'controller.Tt' = 1e-320 s: expected 0 or >= 2.2\d+e-308 s"),
    ({"T2": 1e-310}, r"'controller.T2' = 1e-310.*eqs. 5-8 give k1 = nan, k2 = inf; "
                     r"expected finite gains"),
    ({"w0": 1e100}, r"'controller.w0' = 1e\+100.*eqs. 5-8 overflow"),
    ({"w0": 1e-80}, r"'controller.w0' = 1e-80.*KP = .*, KI = 0.0; expected finite gains "
                    r"with KP, KI > 0"),
])
def test_values_whose_gains_are_unusable_are_refused(values: dict[str, object],
                                                     message: str) -> None:
    """inf, and design targets whose gains of eqs. 5-8 are not finite, are one ConfigError."""
    with pytest.raises(ConfigError, match=message) as info:
        override(ControllerParams(), values, "controller")
    assert "\n" not in str(info.value)


def test_checks_hold_however_the_params_are_built() -> None:
    """A direct construction or a replace is checked too: no config with inf gains exists."""
    with pytest.raises(ConfigError, match=r"controller\.T2"):
        ControllerParams(T2=1e-310)
    with pytest.raises(ConfigError, match=r"controller\.w0"):
        dataclasses.replace(ControllerParams(), w0=math.inf)
    assert math.isinf(ControllerParams(me_max=math.inf).me_max)  # inf: no limit
