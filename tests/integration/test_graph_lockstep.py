"""The lockstep graph as real processes over DDS: complete streams, equal to the simulator."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import run_cli
from tests.integration.samples import assert_same_samples
from twomass_bags.bagio import read_run, sample_table
from twomass_common import topics

SHORT = """\
name: short
duration: 0.3
w_ref: {interp: step, points: [[0.0, 0.0], [0.02, 0.3]]}
mL: {interp: step, points: [[0.0, 0.0], [0.15, 0.2]]}
"""
TS_NS = 1_000_000
N = 300


def _estimator() -> str | None:
    """An estimator that needs no trained model file, if one is registered."""
    from twomass_estimators import registry

    return next((e for e in ("kalman", "luenberger") if e in registry.available()), None)


class Listener:
    """A test node in this process that keeps the stamp of every message per topic."""

    def __init__(self, names: list[str]) -> None:
        """Subscribe raw to ``names`` and spin in a thread."""
        import rclpy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from twomass_nodes.qos import SAMPLE_QOS
        from twomass_nodes.wire import stamp_ns

        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context)
        self.node = rclpy.create_node("graph_test_listener", context=self.context)
        self.stamps: dict[str, list[int]] = {t: [] for t in names}
        for t in names:
            self.node.create_subscription(
                Clock if t == topics.CLOCK else JointState, t,
                lambda raw, rows=self.stamps[t]: rows.append(stamp_ns(raw)), SAMPLE_QOS,
                raw=True)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.experimental import EventsExecutor

        ex = EventsExecutor(context=self.context)
        ex.add_node(self.node)
        while not self._stop.is_set():
            ex.spin_once(timeout_sec=0.05)
        ex.shutdown()

    def close(self) -> None:
        """Stop spinning and shut the node down."""
        self._stop.set()
        self._thread.join(timeout=5)
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def short_scenario(tmp_path: Path) -> Path:
    """A 0.3 s scenario: a speed step and a load step."""
    p = tmp_path / "short.yaml"
    p.write_text(SHORT)
    return p


@pytest.fixture
def listener(ros_env: dict[str, str]) -> Iterator[Listener]:
    """A test node on the test's own domain, up before the graph starts."""
    est = _estimator()
    names = [topics.CLOCK, topics.REFERENCE, topics.MEASUREMENT, topics.STATE,
             topics.COMMAND] + ([topics.estimate_topic(est)] if est else [])
    lis = Listener(names)
    yield lis
    lis.close()


def test_lockstep_graph_equals_offline_simulation(ros_env: dict[str, str], tmp_path: Path,
                                                  short_scenario: Path,
                                                  listener: Listener) -> None:
    """Graph bag and simulator bag agree in every exported column within 1e-9; no sample
    is skipped or doubled on any sample topic, seen by a test node and in the bag."""
    est = _estimator()
    run = ["--scenario", str(short_scenario), "--plant", "rig", "--set", "plant.seed=7"]
    if est:
        run += ["--feedback", est]
    graph_bag, sim_bag = tmp_path / "graph.bag", tmp_path / "sim.bag"
    run_cli("launch", *run, "--record", str(graph_bag), env=ros_env, timeout=120, check=True)
    run_cli("simulate", *run, "--out", str(sim_bag), env=ros_env, check=True)

    want = list(range(0, N * TS_NS, TS_NS))
    for topic, stamps in listener.stamps.items():
        assert stamps == want, f"{topic}: {len(stamps)} messages, not one per sample"

    g, s = read_run(graph_bag), read_run(sim_bag)
    for topic in listener.stamps:
        if topic != topics.CLOCK:
            assert g.topic(topic).t_ns.tolist() == want, topic
    assert g.info["source"] == "launch" and g.info["feedback"] == (est or "true")
    tg, ts = sample_table(g), sample_table(s)
    assert_same_samples(tg, ts)
    # The run did something: the load speed follows the step.
    assert abs(ts["w2"][-1] - 0.3) < 0.1
