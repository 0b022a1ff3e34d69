"""The simulated closed loop against the analytic transfer function and against itself."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from twomass_control.controller import SpeedController
from twomass_estimators import registry
from twomass_plant import Plant
from twomass_sim import simulate
from twomass_sim.loop import LoopResult, run_loop
from twomass_sim.runconfig import resolve


def simulate_cfg(**kw: object) -> tuple[object, LoopResult]:
    """Resolve and run a configuration; returns (config, result)."""
    cfg = resolve(**kw)  # type: ignore[arg-type]
    return cfg, simulate.run(cfg).result


def test_ideal_loop_matches_the_transfer_function() -> None:
    """w2/w_ref = w0^3 (4 xi s + w0) / (s^2 + 2 xi w0 s + w0^2)^2, up to sampling."""
    cfg, res = simulate_cfg(scenario="step", plant="ideal", feedback="true")
    w0, xi = cfg.controller.w0, cfg.controller.xi  # type: ignore[attr-defined]
    den = np.polymul([1, 2 * xi * w0, w0**2], [1, 2 * xi * w0, w0**2])
    sys = signal.lti([4 * xi * w0**3, w0**4], den)
    t = np.arange(res.n) * 1e-3
    _, y, _ = signal.lsim(sys, res.w_ref, t)
    w2 = res.state[:, 1]
    err = np.max(np.abs(w2 - y))
    assert err < 0.02 * 0.1  # within 2 % of the 0.1 p.u. step: the sampling effect
    assert np.max(np.abs(w2[t > 0.9] - 0.1)) < 1e-4


def torsional_vibration(r: LoopResult) -> float:
    """RMS of the shaft twist rate w1 - w2 in the band around the resonance (4-25 Hz)."""
    b, a = signal.butter(2, [4.0, 25.0], btype="band", fs=1000.0)
    return float(np.sqrt(np.mean(signal.filtfilt(b, a, r.state[:, 0] - r.state[:, 1]) ** 2)))


def settling_after_load_step(r: LoopResult) -> float:
    """Seconds after the load step at 1.0 s until |w1 - w2| stays below 0.002 p.u."""
    seg = np.abs(r.state[1000:1900, 0] - r.state[1000:1900, 1])
    return float((np.nonzero(seg > 0.002)[0][-1] + 1) * 1e-3)


def test_classical_pi_oscillates_more_than_true_feedback() -> None:
    """On closed_loop the classical PI vibrates more and rings longer after the load step."""
    _, fb = simulate_cfg(scenario="closed_loop", plant="rig", feedback="true")
    _, pi = simulate_cfg(scenario="closed_loop", plant="rig", feedback="none")
    # Measured: 1.41x the vibration, 0.267 s against 0.177 s of ringing (docs/simulation.md).
    assert torsional_vibration(pi) > 1.25 * torsional_vibration(fb)
    assert settling_after_load_step(pi) > 1.3 * settling_after_load_step(fb)


class Passthrough:
    """A stand-in estimator (the tests' own): w2 = w1, ms = 0."""

    name = "pass"
    connections = None

    def reset(self) -> None:
        """Nothing to forget."""

    def step(self, w1: float, me: float) -> tuple[float, float]:
        """Return (w1, 0)."""
        return w1, 0.0


@pytest.mark.pinned
@pytest.mark.parametrize("feedback", ["true", "none"])
def test_fused_and_stepped_loops_agree_to_the_bit(feedback: str) -> None:
    """The fused C loop and the per-sample loop (used with estimators) give identical samples."""
    cfg = resolve(scenario="closed_loop", plant="rig", feedback=feedback)
    w_ref, mLa, mLp = cfg.scenario.samples(cfg.plant.Ts)

    def run(ests: list[object]) -> LoopResult:
        return run_loop(Plant(cfg.plant), SpeedController(cfg.controller,
                        feedbacks=cfg.feedbacks), w_ref, mLa, mLp, feedback=feedback,
                        estimators=ests)  # type: ignore[arg-type]

    a, b = run([]), run([Passthrough()])
    assert a.n == b.n == w_ref.size
    assert np.array_equal(a.state, b.state)
    assert np.array_equal(a.meas, b.meas)
    assert np.array_equal(a.command, b.command)


@pytest.mark.pinned
def test_runs_repeat_to_the_bit() -> None:
    """Same scenario, preset and seed: the same run."""
    _, a = simulate_cfg(scenario="testing", plant="rig")
    _, b = simulate_cfg(scenario="testing", plant="rig")
    assert np.array_equal(a.state, b.state) and np.array_equal(a.meas, b.meas)


class Broken(Passthrough):
    """An estimator that fails after 100 samples."""

    name = "broken"

    def __init__(self) -> None:
        """Start counting."""
        self.k = 0

    def step(self, w1: float, me: float) -> tuple[float, float]:
        """Return NaN from sample 100 on."""
        self.k += 1
        return (float("nan"), 0.0) if self.k > 100 else (w1, 0.0)


def test_nan_estimate_stops_the_run_and_says_where() -> None:
    """A NaN from the fed-back estimator ends the run with a message, keeping what came before."""
    cfg = resolve(scenario="step", plant="clean")
    w_ref, mLa, mLp = cfg.scenario.samples(cfg.plant.Ts)
    res = run_loop(Plant(cfg.plant), SpeedController(cfg.controller), w_ref, mLa, mLp,
                   feedback="broken", estimators=[Broken()])  # type: ignore[list-item]
    assert res.n == 100
    assert "broken" in res.error and "0.1000 s" in res.error


def _param_types(params: str) -> list[str]:
    """C parameter types of a prototype's parameter list, names dropped."""
    return [" ".join(re.sub(r"\w+\s*$", "", p).replace("*", " * ").split())
            for p in params.split(",")]


def test_fused_loop_gets_a_step_of_the_plants_callback_type() -> None:
    """tc_control_step_opaque has the signature of the plant's tm_control_fn (both headers)."""
    import twomass_control
    import twomass_plant

    plant_h = (Path(twomass_plant.__file__).parent / "csrc" / "plant_kernels.h").read_text()
    control_h = (Path(twomass_control.__file__).parent / "csrc" / "control_kernels.h").read_text()
    fn = re.search(r"typedef (\w+) \(\*tm_control_fn\)\((.*?)\);", plant_h, re.S)
    step = re.search(r"^(\w+) tc_control_step_opaque\((.*?)\);", control_h, re.S | re.M)
    assert fn is not None and step is not None
    assert fn.group(1) == step.group(1) == "double"
    assert _param_types(fn.group(2)) == _param_types(step.group(2))
    assert _param_types(fn.group(2))[:2] == ["const void *", "double *"]


@pytest.mark.parametrize("name", registry.available())
def test_every_estimator_fed_back_from_standstill_keeps_the_drive_still(name: str) -> None:
    """closed_loop, rig, fed back from the first sample: |me_ref| < 0.1 p.u. in 100 ms.

    w_ref is 0 then: a larger torque command is a kick the estimator's start gave.
    """
    cfg = resolve(scenario="closed_loop", plant="rig", feedback=name, estimators=(name,))
    n = int(round(0.1 / cfg.plant.Ts))
    w_ref, mLa, mLp = (a[:n] for a in cfg.scenario.samples(cfg.plant.Ts))
    assert not w_ref.any()
    est = registry.create(name, preset=cfg.preset)
    res = run_loop(Plant(cfg.plant), SpeedController(cfg.controller), w_ref, mLa, mLp,
                   feedback=name, estimators=[est])
    assert res.n == n, res.error
    worst = float(np.abs(res.command[:, 0]).max())
    assert worst < 0.1, (name, worst, int(np.abs(res.command[:, 0]).argmax()))
