"""``twomass-estimator``: any registered estimator as a managed (lifecycle) ROS 2 node.

Subscribes /twomass/measurement only (never the true state) and publishes
/twomass/estimate/<estimator> [w2, ms] with the stamp of the measurement it used.
Lockstep: one step per measured sample. Real-time: one step every Ts of wall-clock
time on the newest measurement.

Lifecycle (the standard services and ``transition_event``, so any lifecycle client
drives it; ``twomass estimator ...`` is one):

- configure builds the estimator from ``estimator``, ``model`` and its parameters, and
  refuses with the reason in the log and in ``~/describe``; it warms the new estimator
  on the last measurements the node kept, so it joins the run where the run is;
- activate publishes, deactivate stops publishing; the estimator keeps stepping while
  inactive, so re-activation is warm. The publisher itself lives as long as the node:
  DDS readers did not take the samples of a publisher created anew on the same topic
  (measured here), and a controller fed by it must go on hearing it after a reload;
- cleanup drops the estimator, shutdown ends the process.

``autostart`` (default true) configures and activates at start-up, which is what a
launched graph wants; a refused configuration then ends the process with exit code 2.
A node started into a running graph (``follow_run``) ends by itself when the run's
launcher goes away: at once where that launcher runs on this machine (it lets go of the
domain's lock, ``twomass_nodes.locks``), else once discovery no longer shows it.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable
from typing import Any

from lifecycle_msgs.msg import Transition
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from rclpy.publisher import Publisher
from std_srvs.srv import Trigger

from twomass_bags.codec import JointStateCodec
from twomass_common import topics
from twomass_common.config import to_dict
from twomass_common.errors import ConfigError, TwomassError
from twomass_estimators import registry
from twomass_estimators.base import Estimator, Stepper
from twomass_nodes import locks
from twomass_nodes.executor import run_node
from twomass_nodes.join import SampleJoin, Values
from twomass_nodes.params import ConfigParameters, declare_value
from twomass_nodes.prestart import PREWARM
from twomass_nodes.sample_node import SampleNode
from twomass_nodes.wire import JointStateReader

__all__ = ["HISTORY", "EstimatorNode", "main"]

# Measurements kept to warm a (re)configured estimator: 2 s at 1 kHz covers the memory
# of every shipped estimator (the Laguerre filters' ~30 ms, the observers' poles).
HISTORY = 2000
RT_INBOX = 1000  # real time: measurements kept between two periods (1 s at 1 kHz)
RUN_GONE_CHECK = 0.5  # s of wall-clock time between two looks for the run's launcher
RUN_GONE_LOOKS = 6

Callback = Callable[[LifecycleState], TransitionCallbackReturn]


class EstimatorNode(LifecycleNodeMixin, SampleNode):  # type: ignore[misc]
    """Estimates (w2, ms) from the measured w1 and me, sample by sample."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare the parameters, wire the topics; configure and activate on autostart."""
        SampleNode.__init__(self, "estimator", **kwargs)  # kwargs: rclpy Node options
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        _guard_change_state(self)
        self.kind = str(declare_value(self, "estimator", "", "registered estimator name "
                                      "(e.g. nn_ff, kalman)", read_only=True)) or "(empty)"
        declare_value(self, "model", "", "model file of a network, or parameter file of an "
                      "observer (empty: the one for the preset); read at configure")
        self.preset = str(declare_value(self, "preset", "rig", "measurement preset of the "
                                        "run", read_only=True))
        autostart = bool(declare_value(self, "autostart", True, "configure and activate at "
                                       "start-up", read_only=True))
        self.follow_run = bool(declare_value(
            self, "follow_run", False, "end when the run's launcher goes away (a node "
            "started into a running graph)", read_only=True))
        if self.kind not in registry.available():
            raise ConfigError(f"unknown estimator {self.kind!r} (expected one of: "
                              f"{', '.join(registry.available())})")
        # Read once: a look at the entry points takes tens of ms, in the sample loop.
        self._origin = registry.origin(self.kind)
        # An estimator with a typed config (kalman, luenberger) gets one read-only ROS
        # parameter per field, described and range-checked, overridable with -p.
        cfg = registry.config_of(self.kind, preset=self.preset, model=self._model())
        self.options: dict[str, Any] = {}
        if cfg is not None:
            self.options = to_dict(ConfigParameters(self, cfg, self.kind, read_only=True).cfg)
        # The sampling period: the config's own field where it has one (its model is
        # discretised at it), else a parameter of the node (real-time stepping).
        Ts = self.options.get("Ts") or declare_value(
            self, "Ts", 0.001, "sampling period (real-time stepping)", unit="s", lo=1e-6,
            read_only=True)
        self.set_period(float(Ts))
        self.topic = topics.estimate_topic(self.kind)
        self.est: Estimator | None = None
        self._stepper: Stepper | None = None  # the estimator, told of missed samples
        self._last_t: int | None = None  # stamp of the last sample stepped on [ns]
        self.generation = 0  # configurations so far; 1 is the first
        self.samples = 0  # estimates published
        self.last_error = ""
        self._publisher: Publisher | None = None  # created at the first activate
        self._pub: Publisher | None = None  # the publisher while active, else None
        self._codec = JointStateCodec(topics.ESTIMATE_NAMES)
        self._frame = ""
        self._codec_not_valid = JointStateCodec(topics.ESTIMATE_NAMES,
                                                topics.estimate_frame("", False))
        self._history: deque[tuple[int, float, float]] = deque(maxlen=HISTORY)
        # (t, w2, ms, valid) not published yet
        self._latest: tuple[int, float, float, bool] | None = None
        self._published_t = -1
        self._rt_used = -1  # real time: stamp of the last measurement stepped on
        # Real time: the measurements received since the last period, oldest first.
        self._rt_inbox: deque[tuple[int, Values]] = deque(maxlen=RT_INBOX)
        self._meas = JointStateReader(("w1", "me"), topics.MEASUREMENT)
        # A node started while the run goes on joins at the first sample it sees.
        self.join = SampleJoin(self._step, Ts_ns=self.Ts_ns, realtime=self.realtime,
                               first_t=None)
        self.join.add("meas")
        self.raw_subscription(topics.MEASUREMENT, self._on_measurement,
                              history=not self.follow_run)
        self.create_service(Trigger, "~/describe", self._describe)
        self.follow_sample_time()
        self._run_seen = False
        self._run_gone = 0
        self._next_run_check = 0.0
        self._domain = os.environ.get("ROS_DOMAIN_ID", "0")
        # Started into a run whose launcher holds the domain's lock on this machine.
        self._run_here = self.follow_run and locks.domain_held(self._domain) is True
        self._autostarting = autostart
        if autostart:
            ok = self.trigger_configure() == TransitionCallbackReturn.SUCCESS
            self._autostarting = False
            if not ok:
                raise ConfigError(self.last_error or f"estimator {self.kind}: configure "
                                  "failed")
            self.trigger_activate()

    def _model(self) -> str | None:
        return str(self.get_parameter("model").value) or None

    # -- lifecycle --------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build and validate the estimator; warm it on the kept measurements."""
        try:
            model = self._model()
            options = self.options
            if model is not None and registry.config_of(self.kind, preset=self.preset) \
                    is not None:
                options = {}  # an observer's parameter file brings its own settings
            est = registry.create(self.kind, preset=self.preset, model=model, **options)
            stepper = Stepper(est)
            stepper.reset()
            latest = None
            last_t = None
            for t, w1, me in self._history:
                w2, ms, ok = stepper.step(w1, me, self._missed(last_t, t))
                last_t = t
                latest = (t, w2, ms, ok)
        except TwomassError as exc:
            self.last_error = str(exc)
            if not self._autostarting:  # at start-up the node's one error line says it
                self.get_logger().error(f"configure refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        except Exception:
            self.last_error = traceback.format_exc().strip().splitlines()[-1]
            self.get_logger().error(f"configure failed:\n{traceback.format_exc()}")
            return TransitionCallbackReturn.FAILURE
        self.est = est
        self._stepper = stepper
        self._last_t = last_t
        self.generation += 1
        self.last_error = ""
        # Estimates of a second model carry its generation, so the controller can tell a
        # new model from a step of the old one (and absorb it: bumpless).
        self._frame = "" if self.generation == 1 else str(self.generation)
        self._codec = JointStateCodec(topics.ESTIMATE_NAMES, self._frame)
        self._codec_not_valid = JointStateCodec(
            topics.ESTIMATE_NAMES, topics.estimate_frame(self._frame, False))
        if latest is not None and latest[0] > self._published_t:
            self._latest = latest
        if self.generation > 1 or self._history:
            # (not at start-up: a node that then refuses a bad option says one line only)
            self.get_logger().info(f"configured {self.kind} (generation "
                                   f"{self.generation}, model {model or 'shipped'}, warmed "
                                   f"on {len(self._history)} samples)")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Publish from now on; an estimate the run waits for goes out at once."""
        if self._publisher is None:
            self._publisher = self.sample_publisher(self.topic)
        self._pub = self._publisher
        if self._latest is not None:
            self._publish(*self._latest)
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop publishing; the estimator keeps stepping."""
        self._pub = None
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop the estimator."""
        self.est = None
        self._stepper = None
        self._latest = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """End the node's loop with exit code 0."""
        self._pub = None
        self.est = None
        self.request_stop()
        return TransitionCallbackReturn.SUCCESS

    def state_label(self) -> str:
        """The lifecycle state: unconfigured, inactive, active or finalized."""
        return str(self._state_machine.current_state[1])

    def _describe(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        """``~/describe``: what ``twomass estimator list`` shows, as JSON."""
        response.success = True
        response.message = json.dumps({
            "name": self.kind, "implementation": self._origin,
            "state": self.state_label(), "model": self._model() or "",
            "preset": self.preset, "samples": self.samples, "generation": self.generation,
            "topic": self.topic, "last_error": self.last_error, "mode": self.mode})
        return response

    # -- stepping ---------------------------------------------------------------------

    def _missed(self, last_t: int | None, t: int) -> int:
        """Periods missed between two measured samples, from their stamps (real time)."""
        if last_t is None:
            return 0
        return max(0, round((t - last_t) / self.Ts_ns) - 1)

    def _publish(self, t: int, w2: float, ms: float, valid: bool = True) -> None:
        if self._pub is None:
            self._latest = (t, w2, ms, valid)
            return
        codec = self._codec if valid else self._codec_not_valid
        self._pub.publish(codec.encode_one(t, (w2, ms)))  # type: ignore[arg-type]
        self._published_t = t
        self._latest = None
        self.samples += 1

    def _step(self, t: int, v: dict[str, Values]) -> bool:
        """One estimator step; a non-finite estimate ends the node instead of spreading.

        The gap since the last sample stepped on (a late plant, a late tick) is told
        to the estimator first; a not-valid estimate goes out marked in its frame_id.
        """
        w1, me = v["meas"]
        self._history.append((t, w1, me))
        if self._stepper is None:
            return True
        w2, ms, ok = self._stepper.step(w1, me, self._missed(self._last_t, t))
        self._last_t = t
        if not (math.isfinite(w2) and math.isfinite(ms)):
            self.finish(1, f"estimator {self.kind!r} returned a non-finite estimate "
                        f"at t = {t / 1e9:.4f} s")
            return False
        self._publish(t, w2, ms, ok)
        return True

    def _on_measurement(self, raw: bytes) -> None:
        t, v = self._meas.read(raw)
        if self.realtime:
            self.start_realtime()
            self._rt_inbox.append((t, v))
            return
        self.sample_time(t)
        self.join.offer("meas", t, v)

    def on_tick(self) -> None:
        """Real-time period: step on every measurement received since the last one.

        A late period (this node's, not the plant's) steps its backlog in order, so a
        sample that did arrive is used as measured, not bridged with the held input.
        A period without a new measurement (the plant late) steps nothing: stepping the
        same sample twice would publish two estimates with one stamp.
        """
        inbox = self._rt_inbox
        while inbox:
            t, v = inbox.popleft()
            if t > self._rt_used:
                self._rt_used = t
                if not self._step(t, {"meas": v}):
                    return

    def poll(self) -> None:
        """A node that follows the run ends once the run's launcher is gone."""
        if not self.follow_run:
            return
        now = time.monotonic()
        if now < self._next_run_check:
            return
        self._next_run_check = now + RUN_GONE_CHECK
        if self._run_here:
            # The launcher runs on this machine: its lock of the domain says at once.
            if locks.domain_held(self._domain) is False:
                self.finish(0, "the run ended")
            return
        up = self.count_publishers(topics.RUN_INFO) > 0
        if up:
            self._run_seen = True
            self._run_gone = 0
        elif self._run_seen:
            # Discovery on a loaded machine can miss a publisher for a moment: only a
            # launcher gone for RUN_GONE_LOOKS looks in a row ends the node.
            self._run_gone += 1
            if self._run_gone >= RUN_GONE_LOOKS:
                self.finish(0, "the run ended")


def _guard_change_state(node: EstimatorNode) -> None:
    """Answer an invalid transition with success = False instead of dying.

    rclpy 7.1.6 raises inside the change_state service callback when the transition is
    not available from the current state, which ends the node (fixed upstream only
    after Jazzy); checking the transition first keeps the node up.
    """
    srv = node._service_change_state
    inner = srv.callback

    def guarded(req: Any, resp: Any) -> Any:
        tid = req.transition.id
        available = node._state_machine.available_transitions
        label = req.transition.label
        ok = any(d[0] == tid for d in available) if not label else \
            any(d[1] == label for d in available)
        if not ok:
            node.get_logger().warning(
                f"transition {label or tid} is not available in state "
                f"{node.state_label()}: refused")
            resp.success = False
            return resp
        return inner(req, resp)

    srv.callback = guarded


# Transition ids, for clients of this module.
TRANSITIONS = {"configure": Transition.TRANSITION_CONFIGURE,
               "activate": Transition.TRANSITION_ACTIVATE,
               "deactivate": Transition.TRANSITION_DEACTIVATE,
               "cleanup": Transition.TRANSITION_CLEANUP,
               "shutdown": Transition.TRANSITION_INACTIVE_SHUTDOWN}


def _prewarmed(name: str) -> list[str] | None:
    """``twomass-estimator --prewarm NAME``: import NAME's code, then read the node's
    arguments, one JSON line, from stdin (``prestart.spawn_estimator``); None at EOF."""
    with contextlib.suppress(Exception):  # the node reports it, with its arguments
        registry.preload(name)
    line = sys.stdin.readline()
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    if not line.strip():
        return None  # the caller gave up (no run, a refusal): nothing to start
    return [sys.argv[0], *json.loads(line)]


def main() -> None:
    """Console script ``twomass-estimator``."""
    args: list[str] | None = sys.argv
    if len(sys.argv) == 3 and sys.argv[1] == PREWARM:
        args = _prewarmed(sys.argv[2])
        if args is None:
            sys.exit(0)
    sys.exit(run_node(EstimatorNode, prog="twomass-estimator", args=args))
