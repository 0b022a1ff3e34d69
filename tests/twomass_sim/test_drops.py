"""Missed samples offline: ``--drop-samples`` SPEC, the gapped loop and its targets."""

from __future__ import annotations

import numpy as np
import pytest

from twomass_common.errors import ConfigError
from twomass_sim import simulate
from twomass_sim.drops import drop_mask, parse_drops
from twomass_sim.runconfig import resolve

SHIPPED = ("kalman", "kalman_adaptive", "luenberger", "nn_ff", "nn_cf", "nn_ff_opt",
           "linear", "nn_ff_robust", "nn_cf_robust", "nn_plus")
# Gaps of 2, 6, 21 and 100 ms on closed_loop, away from the load steps at 1 s and 3 s
# and the reversal at 2.0-2.5 s (where the robust networks' gap-free error already nears
# 0.05 p.u.).
GAPS = [(0.163, 2.0), (0.6, 6.0), (1.5, 21.0), (3.35, 100.0)]
SETTLED = 0.05  # p.u., from 20 ms after a gap ends
BOUND = 0.2  # p.u., any valid estimate
TS = 0.001


def test_parse_drops_reads_pairs() -> None:
    """T in s and length in ms, comma separated."""
    assert parse_drops("0.163:2, 1.0:21") == [(0.163, 2.0), (1.0, 21.0)]


@pytest.mark.parametrize("spec", ["", "1.0", "a:2", "1.0:0", "-1:2", "1:nan", "1:2,"])
def test_parse_drops_refuses_bad_spec(spec: str) -> None:
    """A bad SPEC is one ConfigError naming the expected form."""
    with pytest.raises(ConfigError, match="expected T:MS"):
        parse_drops(spec)


def test_drop_mask_marks_the_gap_samples() -> None:
    """A 21 ms gap at 1 s drops samples 1000..1020; sample 0 is never dropped."""
    m = drop_mask([(1.0, 21.0), (0.0, 3.0)], 2000, TS)
    assert np.flatnonzero(m).tolist() == [1, 2, *range(1000, 1021)]


def _errors(feedback: str, ests: tuple[str, ...]):  # type: ignore[no-untyped-def]
    cfg = resolve(scenario="closed_loop", plant="rig", feedback=feedback, estimators=ests,
                  params_file=None, assignments=[])
    r = simulate.run(cfg, GAPS).result
    assert r.error == "" and r.delivered is not None and r.valid is not None
    return r


def _check(r, name: str) -> None:  # type: ignore[no-untyped-def]
    n = r.n
    k = np.arange(n)
    err = np.abs(r.estimates[name][:n] - r.state[:n, [1, 2]]).max(axis=1)
    ok = r.valid[name][:n] & r.delivered[:n]
    assert err[ok].max() < BOUND, name
    for t, ms in GAPS:
        end = int(round(t / TS)) + int(round(ms * 1e-3 / TS))
        late = ok & (k >= end + 20) & (k < end + 400)
        assert late.any()
        assert err[late].max() < SETTLED, (name, ms, float(err[late].max()))


def test_every_estimator_survives_gaps_alongside_true_feedback() -> None:
    """Gaps of 2-100 ms: every shipped estimator within the bounds once settled."""
    r = _errors("true", SHIPPED)
    for name in SHIPPED:
        _check(r, name)
    # Only a gap past an estimator's bound leaves it not valid a while: the networks
    # re-start after 100 ms; the observers predict through it, the Luenberger observer
    # not trusted until its corrections have pulled it back in.
    lost = {n: int((~r.valid[n] & r.delivered).sum()) for n in SHIPPED}
    assert lost["kalman"] == lost["kalman_adaptive"] == 0, lost
    assert all(0 < lost[n] <= 120 for n in SHIPPED if not n.startswith("kalman")), lost


@pytest.mark.parametrize("name", SHIPPED)
def test_every_estimator_survives_gaps_fed_back(name: str) -> None:
    """Fed back through the same gaps, the bounds hold and me_ref stays sane."""
    r = _errors(name, (name,))
    _check(r, name)
    # The gaps add no torque command beyond 0.3 p.u. over the same run without gaps.
    cfg = resolve(scenario="closed_loop", plant="rig", feedback=name, estimators=(name,),
                  params_file=None, assignments=[])
    r0 = simulate.run(cfg).result
    assert np.abs(r.command[:r.n, 0]).max() <= np.abs(r0.command[:r0.n, 0]).max() + 0.3


def test_gapped_bag_lacks_the_dropped_samples(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The bag has no measurement, command or estimate in a gap; state has every sample."""
    cfg = resolve(scenario="closed_loop", plant="rig", feedback="nn_ff_opt",
                  estimators=("nn_ff_opt",), params_file=None, assignments=[])
    res = simulate.run(cfg, [(0.5, 10.0), (1.5, 100.0)]).result
    counts = simulate.write_run(tmp_path / "bag", cfg, res, drops="0.5:10,1.5:100")
    assert counts["/twomass/state"] == 4000
    assert counts["/twomass/measurement"] == counts["/twomass/command"] == 4000 - 110
    assert counts["/twomass/estimate/nn_ff_opt"] == 4000 - 110
    from twomass_bags.bagio import read_run

    assert read_run(tmp_path / "bag").info["drop_samples"] == "0.5:10,1.5:100"


def test_plugin_without_bridge_gets_the_generic_one() -> None:
    """A plug-in lacking bridge/valid is stepped on the held sample, reset past the bound."""
    from twomass_estimators.base import MAX_GAP, SETTLE, Stepper

    class Counting:
        name = "counting"
        connections = None

        def __init__(self) -> None:
            self.k = 0
            self.resets = 0

        def reset(self) -> None:
            self.k = 0
            self.resets += 1

        def step(self, w1: float, me: float) -> tuple[float, float]:
            self.k += 1
            return w1, me

    e = Counting()
    s = Stepper(e)
    s.reset()
    assert s.step(0.1, 0.2) == (0.1, 0.2, True)
    assert s.step(0.3, 0.4, missed=5)[2] and e.k == 7
    s.step(0.3, 0.4, missed=MAX_GAP + 1)
    assert e.resets == 2 and not s.valid
    for _ in range(SETTLE - 1):
        s.step(0.3, 0.4)
    assert s.valid


def test_evaluate_judges_a_gapped_bag_as_the_graph_runs_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """`evaluate` on a bag that missed samples: every estimator is told of the gaps and
    scored on its valid estimates; the bag still cannot train (windows across a gap)."""
    from twomass_common.errors import BagError
    from twomass_estimators.evaluation.evaluate import evaluate_run, format_table
    from twomass_estimators.neural.dataset import load_runs

    cfg = resolve(scenario="closed_loop", plant="rig", feedback="kalman",
                  estimators=("kalman",), params_file=None, assignments=[])
    res = simulate.run(cfg, [(0.5, 10.0), (1.5, 100.0)]).result
    simulate.write_run(tmp_path / "bag", cfg, res, drops="0.5:10,1.5:100")
    ev = evaluate_run(tmp_path / "bag", names=["kalman", "nn_ff_opt"])
    assert ev.metrics["missed_samples"] == 110
    for name in ("kalman", "nn_ff_opt"):
        m = ev.metrics["estimators"][name]
        assert 3000 < m["samples_judged"] <= 4000 - 110
        assert m["w2"]["max_abs"] < BOUND and m["ms"]["max_abs"] < BOUND
    # The networks re-start after the 100 ms gap and are not judged while they settle.
    assert ev.metrics["estimators"]["nn_ff_opt"]["samples_judged"] < \
        ev.metrics["estimators"]["kalman"]["samples_judged"]
    assert "110 missed" in format_table(ev)
    with pytest.raises(BagError, match="expected a complete run"):
        load_runs([tmp_path / "bag"])
