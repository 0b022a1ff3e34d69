"""``twomass simulate``: run the closed loop offline and write the run as a bag."""

from __future__ import annotations

import contextlib
import errno
import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twomass_bags.bagio import RunWriter, string_message
from twomass_bags.codec import JointStateCodec
from twomass_common import topics
from twomass_common.errors import BagError
from twomass_control.controller import SpeedController
from twomass_estimators import registry
from twomass_plant.plant import Plant
from twomass_sim.loop import LoopResult, run_loop
from twomass_sim.runconfig import RunConfig

__all__ = ["SimulationSummary", "run", "stamps_ns", "write_run"]


def stamps_ns(n: int, Ts: float) -> np.ndarray:
    """Sample times t_k = k Ts in integer nanoseconds (no drift over long runs)."""
    return np.arange(n, dtype=np.int64) * int(round(Ts * 1e9))


@dataclass
class SimulationSummary:
    """What a finished simulation reports."""

    samples: int
    duration: float  # s of simulated time
    wall: float  # s of wall-clock time in the loop
    result: LoopResult


def run(cfg: RunConfig) -> SimulationSummary:
    """Run the closed loop of ``cfg`` and return the per-sample arrays."""
    w_ref, mLa, mLp = cfg.scenario.samples(cfg.plant.Ts)
    ests = [registry.create(name, preset=cfg.preset, model=cfg.models.get(name))
            for name in cfg.estimators]
    ctrl = SpeedController(cfg.controller, feedbacks=cfg.feedbacks)
    t0 = time.perf_counter()
    res = run_loop(Plant(cfg.plant), ctrl, w_ref, mLa, mLp, feedback=cfg.feedback,
                   estimators=ests)
    return SimulationSummary(res.n, res.n * cfg.plant.Ts, time.perf_counter() - t0, res)


def write_run(out: str | Path, cfg: RunConfig, res: LoopResult, *, storage: str = "mcap",
              compress: bool = True, source: str = "simulate") -> dict[str, int]:
    """Write a run in the topic contract; returns the message count per topic."""
    n = res.n
    t = stamps_ns(n, cfg.plant.Ts)
    blocks: list[tuple[str, np.ndarray]] = [
        (topics.REFERENCE, JointStateCodec(topics.REFERENCE_NAMES)
         .encode_rows(t, res.w_ref[:n])),
        (topics.MEASUREMENT, JointStateCodec(topics.MEASUREMENT_NAMES)
         .encode_rows(t, res.meas[:n])),
        (topics.STATE, JointStateCodec(topics.STATE_NAMES).encode_rows(t, res.state[:n])),
        (topics.COMMAND, JointStateCodec(topics.COMMAND_NAMES, cfg.feedback)
         .encode_rows(t, res.command[:n])),
    ]
    for name, values in res.estimates.items():
        blocks.append((topics.estimate_topic(name),
                       JointStateCodec(topics.ESTIMATE_NAMES).encode_rows(t, values[:n])))
    info = {**cfg.record(), "source": source, "samples": n}
    writer = RunWriter(out, storage=storage, compress=compress)
    try:
        writer.add(topics.RUN_INFO, topics.STRING)
        for topic, _ in blocks:
            writer.add(topic, topics.JOINT_STATE)
        writer.set_run_info(info)
        writer.write(topics.RUN_INFO, 0, string_message(json.dumps(info, sort_keys=True)))
        # Sample by sample across topics, so the bag is in time order as a recorder's is.
        writer.write_samples([b[0] for b in blocks], t, [b[1] for b in blocks])
        writer.close()
    except BaseException as exc:
        # A simulated run can be made again; half a bag would only look like a run.
        with contextlib.suppress(Exception):
            writer.close()
        shutil.rmtree(writer.path, ignore_errors=True)
        if isinstance(exc, OSError):
            why = "the disk is full" if exc.errno == errno.ENOSPC else (exc.strerror or
                                                                        str(exc))
            raise BagError(f"output bag '{writer.path}': cannot write ({why}); no bag was "
                           "kept") from None
        raise
    return dict(writer.counts)
