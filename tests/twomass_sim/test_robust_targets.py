"""The robust networks against the targets they were made for, measured as the sweep does.

Over T2 in [0.5, 2]x of the rig (open-loop ``testing`` runs, true feedback, the
estimators' models nominal): each robust network's worst eq. 12 error, of w2 and of ms,
is at most 1.5x its own at the nominal point and at least 30 % below the worst of the
nominal ``kalman``; at the nominal point it is at most 10 % above the shipped rig
network of the same kind (docs/robustness.md gives the measured table). Fed back in
the closed loop, it does about as well as the nominal network.
"""

from __future__ import annotations

import numpy as np
import pytest

from twomass_sim.experiment import (
    ROBUST_FACTORS,
    metrics_of,
    point_metrics,
    robustness_plan,
    run_offline,
)

# Each robust network and the shipped rig network of its kind.
PAIRS = {"nn_ff_robust": "nn_ff", "nn_cf_robust": "nn_cf"}


@pytest.fixture(scope="module")
def errors(tmp_path_factory: pytest.TempPathFactory) -> dict[float, dict[str, dict[str, float]]]:
    """eq. 12 [%] per factor, estimator and signal, from the sweep's open-loop runs."""
    out = tmp_path_factory.mktemp("rob")
    ests = ("kalman", *PAIRS, *PAIRS.values())
    table: dict[float, dict[str, dict[str, float]]] = {}
    for pt in robustness_plan(out, factors=ROBUST_FACTORS, estimators=ests):
        run_offline(pt.open_loop)  # the closed-loop runs are not needed here
        figures = point_metrics(pt)
        table[pt.factor] = {e: {s: figures[e][f"eq12_{s}"] for s in ("w2", "ms")}
                            for e in ests}
    return table


@pytest.mark.parametrize("signal", ["w2", "ms"])
@pytest.mark.parametrize("name", list(PAIRS))
def test_robust_network_meets_its_targets(errors: dict[float, dict[str, dict[str, float]]],
                                          name: str, signal: str) -> None:
    """Flat over T2, well below the nominal Kalman filter's worst, close to nominal at x1."""
    own = [errors[f][name][signal] for f in errors]
    nominal = errors[1.0][name][signal]
    kalman_worst = max(errors[f]["kalman"][signal] for f in errors)
    assert max(own) <= 1.5 * nominal, own
    assert max(own) <= 0.7 * kalman_worst, (own, kalman_worst)
    assert nominal <= 1.1 * errors[1.0][PAIRS[name]][signal]


@pytest.fixture(scope="module")
def closed_loops(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, float | None]]:
    """ITAE and the torque's spread at constant speed, each network fed back, nominal T2."""
    out = tmp_path_factory.mktemp("cl")
    (pt,) = robustness_plan(out, factors=(1.0,), estimators=(*PAIRS, *PAIRS.values()))
    figures = {}
    for run in pt.closed:
        assert run_offline(run) == ""
        perf, cols = metrics_of(run)
        steady = (cols["t"] >= 1.5) & (cols["t"] < 1.75)  # w_ref 0.5, load on, settled
        figures[run.source] = {"itae": perf["itae"],
                               "me_std": float(np.std(cols["me"][steady]))}
    return figures


@pytest.mark.parametrize("name", list(PAIRS))
def test_fed_back_robust_network_keeps_the_torque_calm(
        closed_loops: dict[str, dict[str, float]], name: str) -> None:
    """ITAE within 5 % of the nominal network's; the torque does not chatter.

    Trained without dithered inputs, the load-speed networks fed back made the torque
    command swing by 0.05-0.07 p.u. (std) at constant speed, against 0.009 with the
    nominal networks, and raised the ITAE by up to 16 %.
    """
    own, ref = closed_loops[name], closed_loops[PAIRS[name]]
    assert own["itae"] <= 1.05 * ref["itae"], (own, ref)
    assert own["me_std"] <= 0.035, (own, ref)
