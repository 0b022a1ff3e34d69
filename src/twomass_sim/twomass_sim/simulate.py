"""``twomass simulate``: run the closed loop offline and write the run as a bag."""

from __future__ import annotations

import contextlib
import errno
import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twomass_bags.bagio import RunWriter, string_message
from twomass_bags.codec import JointStateCodec
from twomass_common import topics
from twomass_common.errors import BagError
from twomass_control.controller import SpeedController
from twomass_estimators import registry
from twomass_plant.plant import Plant
from twomass_sim.drops import drop_mask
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


def run(cfg: RunConfig, drops: list[tuple[float, float]] | None = None) -> SimulationSummary:
    """Run the closed loop of ``cfg`` and return the per-sample arrays.

    ``drops``: gaps (t [s], length [ms]) of samples no estimator or controller sees.
    """
    w_ref, mLa, mLp = cfg.scenario.samples(cfg.plant.Ts)
    mask = drop_mask(drops, w_ref.size, cfg.plant.Ts) if drops else None
    ests = [registry.create(name, preset=cfg.preset, model=cfg.models.get(name))
            for name in cfg.estimators]
    ctrl = SpeedController(cfg.controller, feedbacks=cfg.feedbacks)
    t0 = time.perf_counter()
    res = run_loop(Plant(cfg.plant), ctrl, w_ref, mLa, mLp, feedback=cfg.feedback,
                   estimators=ests, drops=mask)
    return SimulationSummary(res.n, res.n * cfg.plant.Ts, time.perf_counter() - t0, res)


def write_run(out: str | Path, cfg: RunConfig, res: LoopResult, *, storage: str = "mcap",
              compress: bool = True, source: str = "simulate",
              drops: str = "") -> dict[str, int]:
    """Write a run in the topic contract; returns the message count per topic.

    With dropped samples (``res.delivered``) the measurement, command and estimate
    topics lack them, as a real-time run's bag does; reference and state (the plant,
    which ran on) keep every sample. A not-valid estimate is marked in its frame_id.
    """
    n = res.n
    t = stamps_ns(n, cfg.plant.Ts)
    seen = (np.ones(n, dtype=bool) if res.delivered is None else
            np.asarray(res.delivered[:n], dtype=bool))
    ts = t[seen]
    blocks: list[tuple[str, Any]] = [
        (topics.REFERENCE, JointStateCodec(topics.REFERENCE_NAMES)
         .encode_rows(t, res.w_ref[:n])),
        (topics.MEASUREMENT, JointStateCodec(topics.MEASUREMENT_NAMES)
         .encode_rows(ts, res.meas[:n][seen])),
        (topics.STATE, JointStateCodec(topics.STATE_NAMES).encode_rows(t, res.state[:n])),
        (topics.COMMAND, JointStateCodec(topics.COMMAND_NAMES, cfg.feedback)
         .encode_rows(ts, res.command[:n][seen])),
    ]
    for name, values in res.estimates.items():
        valid = None if res.valid is None else res.valid[name][:n][seen]
        rows = values[:n][seen]
        if valid is None or valid.all():
            blocks.append((topics.estimate_topic(name),
                           JointStateCodec(topics.ESTIMATE_NAMES).encode_rows(ts, rows)))
        else:
            blocks.append((topics.estimate_topic(name),
                           _estimate_rows(ts, rows, valid)))
    info = {**cfg.record(), "source": source, "samples": n}
    if drops:
        info["drop_samples"] = drops
    writer = RunWriter(out, storage=storage, compress=compress)
    try:
        writer.add(topics.RUN_INFO, topics.STRING)
        for topic, _ in blocks:
            writer.add(topic, topics.JOINT_STATE)
        writer.set_run_info(info)
        writer.write(topics.RUN_INFO, 0, string_message(json.dumps(info, sort_keys=True)))
        # Sample by sample across topics, so the bag is in time order as a recorder's is.
        if seen.all():
            writer.write_samples([b[0] for b in blocks], t, [b[1] for b in blocks])
        else:
            _write_gapped(writer, blocks, t, seen)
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


def _estimate_rows(t: np.ndarray, rows: np.ndarray, valid: np.ndarray) -> list[bytes]:
    """Estimate messages, each with the frame_id of its validity."""
    codecs = {v: JointStateCodec(topics.ESTIMATE_NAMES, topics.estimate_frame("", v))
              for v in (True, False)}
    return [codecs[bool(ok)].encode_one(int(tk), (float(r[0]), float(r[1])))
            for tk, r, ok in zip(t.tolist(), rows, valid.tolist(), strict=True)]


def _write_gapped(writer: RunWriter, blocks: list[tuple[str, Any]], t: np.ndarray,
                  seen: np.ndarray) -> None:
    """Write a run with dropped samples message by message, in time order."""
    full = {topics.REFERENCE, topics.STATE}
    index = {topic: 0 for topic, _ in blocks}
    for k, tk in enumerate(t.tolist()):
        for topic, rows in blocks:
            if topic not in full and not seen[k]:
                continue
            i = k if topic in full else index[topic]
            index[topic] = i + 1
            r = rows[i]
            writer.write(topic, tk, r if isinstance(r, bytes) else r.tobytes())
