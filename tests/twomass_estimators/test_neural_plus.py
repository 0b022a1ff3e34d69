"""nn_plus (set rig_plus): the observer input design, loading, steps, gaps, and its claim."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from twomass_common.errors import ModelFileError
from twomass_estimators import registry
from twomass_estimators.base import MAX_GAP, SETTLE, Stepper, run_open_loop
from twomass_estimators.neural import modelfile
from twomass_estimators.neural.features import InputDesign, InputStream
from twomass_estimators.neural.observer import ObserverSpec
from twomass_estimators.neural.register import MODELS_DIR, PLUS_NAMES, model_paths
from twomass_estimators.observers.register import kalman


def _measured(n: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """Quantised speed and noisy torque of a drive that reverses (no plant needed)."""
    t = np.arange(n) * 1e-3
    w = 0.4 * np.sin(2 * np.pi * 0.7 * t)
    rng = np.random.default_rng(3)
    w1 = np.round(w / 0.0011494) * 0.0011494
    me = 0.3 * np.cos(2 * np.pi * 0.7 * t) + 0.002 * rng.standard_normal(n)
    return w1, me


def test_observer_state_is_kalmans_estimate() -> None:
    """The design's kf inputs are kalman's [w1, w2, ms, mL] once its gain has settled."""
    design = InputDesign(8, "observer", pole=0.85, observer=ObserverSpec.for_preset("rig"))
    assert design.n_inputs == 20 and design.names()[-4:] == ["kf w1", "kf w2", "kf ms",
                                                             "kf mL"]
    w1, me = _measured()
    X = design.features(w1, me)
    kf = kalman(preset="rig")
    kf.reset()
    xs = np.empty((w1.size, 4))
    for k in range(w1.size):
        kf.step(float(w1[k]), float(me[k]))
        xs[k] = kf.x
    late = slice(1000, None)  # kalman starts at a wider covariance; its gain then settles
    assert np.max(np.abs(X[late, 16:] - xs[late])) < 1e-6
    # The Laguerre part is that of the laguerre design, unchanged.
    lag = InputDesign(8, "laguerre", pole=0.85).features(w1, me)
    assert np.allclose(X[:, :16], lag, rtol=0, atol=1e-12)


def test_observer_design_round_trips_and_refuses_bad_settings() -> None:
    """to_dict / from_dict keep the observer; a missing or bad field is one line."""
    design = InputDesign(8, "observer", pole=0.85, observer=ObserverSpec.for_preset("rig"))
    doc = design.to_dict()
    assert InputDesign.from_dict(doc, "f") == design
    assert "observer" not in InputDesign(8, "laguerre", pole=0.85).to_dict()
    bad = copy.deepcopy(doc)
    del bad["observer"]["q_mL"]
    with pytest.raises(ModelFileError, match=r"inputs\.observer must be a mapping"):
        InputDesign.from_dict(bad, "f")
    bad = copy.deepcopy(doc)
    bad["observer"]["Tc"] = -1.0
    with pytest.raises(ModelFileError, match=r"observer\.Tc"):
        InputDesign.from_dict(bad, "f")
    with pytest.raises(ModelFileError, match="observer settings"):
        InputDesign(8, "laguerre", pole=0.85, observer=ObserverSpec())


def test_nn_plus_is_registered_and_loads_the_shipped_set() -> None:
    """One set for every preset, in models/rig_plus; both files have the observer design."""
    assert set(PLUS_NAMES) <= set(registry.available())
    assert model_paths("nn_plus", preset="clean") == model_paths("nn_plus", preset="rig")
    w2, ms = model_paths("nn_plus")
    assert w2.parent == MODELS_DIR / "rig_plus"
    for p, target in ((w2, "w2"), (ms, "ms")):
        m = modelfile.load(p, target=target)
        assert m.design.form == "observer" and m.arch.arch == "cf"
        doc = json.loads(p.read_text())
        assert doc["training"]["set"] == "rig_plus"
        assert doc["training"]["profiles"]["spec"]["kinds"] == ["step", "ramp", "reversal"]
    est = registry.create("nn_plus", preset="rig")
    assert est.name == "nn_plus" and est.connections is not None
    assert all(math.isfinite(v) for v in est.step(0.1, 0.2))


def test_nn_plus_steps_as_the_whole_run_predicts() -> None:
    """Sample by sample (the node's way) equals the model files' whole-run prediction."""
    est = registry.create("nn_plus", preset="rig")
    w1, me = _measured(800)
    w2_hat, ms_hat = run_open_loop(est, w1, me)
    w2m, msm = (modelfile.load(p) for p in model_paths("nn_plus"))
    assert np.allclose(w2_hat, w2m.predict(w2m.design.features(w1, me)), atol=1e-9)
    assert np.allclose(ms_hat, msm.predict(msm.design.features(w1, me)), atol=1e-9)


def test_nn_plus_bridges_gaps_and_settles_after_a_long_one() -> None:
    """A short gap is bridged (valid); one past MAX_GAP re-starts, not valid for 2 SETTLE."""
    st = Stepper(registry.create("nn_plus", preset="rig"))
    st.reset()
    w1, me = _measured(400)
    for k in range(200):
        st.step(float(w1[k]), float(me[k]))
    _, _, ok = st.step(float(w1[210]), float(me[210]), missed=9)
    assert ok
    w2, ms, ok = st.step(float(w1[300]), float(me[300]), missed=MAX_GAP + 1)
    assert not ok and math.isfinite(w2) and math.isfinite(ms)
    for k in range(2 * SETTLE - 1):  # the observers' settling: twice the networks' own
        *_, ok = st.step(float(w1[301 + k]), float(me[301 + k]))
    assert ok
    # A NaN sample gives NaN and leaves the history as it was.
    assert all(math.isnan(v) for v in st.est.step(math.nan, 0.1))


def test_nn_plus_stream_has_no_history_across_a_reset() -> None:
    """reset(): the next sample is sample 0 again, the same estimate as a fresh estimator."""
    w1, me = _measured(300)
    a = registry.create("nn_plus", preset="rig")
    run_open_loop(a, w1, me)
    a.reset()
    b = registry.create("nn_plus", preset="rig")
    assert a.step(0.2, 0.1) == b.step(0.2, 0.1)
    s = InputStream(InputDesign(4, "observer", pole=0.8, observer=ObserverSpec()))
    assert s.lift.shape == (12, 13) and s.push_raw(0.1, 0.2).shape == (13,)


@pytest.mark.parametrize("profile", ["low_speed"])
def test_nn_plus_beats_kalman_on_a_held_out_profile(profile: str) -> None:
    """The claim, on one held-out profile (8 s, never trained on): below kalman, w2 and ms."""
    from twomass_sim.suite import evaluate_suite

    res = evaluate_suite(["kalman", "nn_plus"], profiles=[profile])
    fig = res["profiles"][profile]["estimators"]
    for s in ("w2", "ms"):
        assert fig["nn_plus"][s]["eq12_percent"] < fig["kalman"][s]["eq12_percent"], fig
