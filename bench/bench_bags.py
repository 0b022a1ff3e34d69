"""Speed of the bag tools: recorder throughput and the player's fastest rate.

1. ``BagRecorder`` alone (no DDS): messages/s written with the graph's message mix
   (reference, measurement, state, command, one estimate: five JointState topics).
2. Over DDS: ``twomass bag play`` of a 1 kHz five-topic bag at rising rate factors into
   a ``twomass bag record`` process; a rate passes when every message arrives. The
   fastest passing rate x 5000 messages/s is the recorder's sustained throughput.

Run with ``.venv/bin/python bench/bench_bags.py [--seconds S] [--rates 1 2 4 ...]``.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from twomass_bags.codec import JointStateCodec
from twomass_bags.writer import BagRecorder
from twomass_common import topics

BIN = Path(sys.executable).parent
MIX = {
    topics.REFERENCE: topics.REFERENCE_NAMES,
    topics.MEASUREMENT: topics.MEASUREMENT_NAMES,
    topics.STATE: topics.STATE_NAMES,
    topics.COMMAND: topics.COMMAND_NAMES,
    topics.estimate_topic("kalman"): topics.ESTIMATE_NAMES,
}


def make_bag(path: Path, n: int, *, storage: str = "mcap", compress: bool = True) -> float:
    """Write n samples of the mix; returns the write rate in messages/s."""
    t = np.arange(n, dtype=np.int64) * 1_000_000
    rng = np.random.default_rng(0)
    rows = {tp: JointStateCodec(names).encode(t, rng.normal(size=(n, len(names))))
            for tp, names in MIX.items()}
    rec = BagRecorder(path, storage=storage, compress=compress)
    for tp in MIX:
        rec.add(tp, topics.JOINT_STATE)
    t0 = time.perf_counter()
    for k in range(n):
        tk = int(t[k])
        for tp in MIX:
            rec.write(tp, tk, rows[tp][k])
    rec.close()
    return n * len(MIX) / (time.perf_counter() - t0)


def play_into_recorder(src: Path, out: Path, rate: float, env: dict[str, str]) -> tuple[int, int]:
    """Play ``src`` at ``rate`` into a recorder; returns (messages sent, messages recorded)."""
    rec = subprocess.Popen([str(BIN / "twomass"), "bag", "record", "-o", str(out), *MIX],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    try:
        play = subprocess.run([str(BIN / "twomass"), "bag", "play", str(src), "--rate",
                               str(rate), "--wait", "20"], capture_output=True, text=True,
                              env=env, check=True)
        time.sleep(1.0)
        rec.send_signal(signal.SIGINT)
        stdout, _ = rec.communicate(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
    sent = int(re.search(r": (\d+) messages,", play.stdout).group(1))  # type: ignore[union-attr]
    got = int(re.search(r": (\d+) messages on", stdout).group(1))  # type: ignore[union-attr]
    return sent, got


def main() -> None:
    """Print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="bag length (1 kHz samples)")
    ap.add_argument("--rates", type=float, nargs="+", default=[1, 2, 4, 8, 16])
    args = ap.parse_args()
    n = int(args.seconds * 1000)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", str(os.getpid() % 200 + 20)))
    tmp = Path(tempfile.mkdtemp(prefix="bench_bags_"))
    try:
        print(f"BagRecorder.write, {len(MIX)} JointState topics, {n} samples each:")
        for storage, compress in (("mcap", True), ("mcap", False), ("sqlite3", False)):
            r = make_bag(tmp / f"w_{storage}_{compress}.bag", n, storage=storage,
                         compress=compress)
            label = f"{storage}{' zstd' if compress else ''}"
            print(f"  {label:<12} {r:>10,.0f} messages/s")
        src = tmp / "src.bag"
        make_bag(src, n)
        print(f"play -> record over DDS ({n * len(MIX)} messages, 5 kHz at rate 1):")
        best = 0.0
        for rate in args.rates:
            sent, got = play_into_recorder(src, tmp / f"rec_{rate:g}.bag", rate, env)
            ok = got == sent
            print(f"  rate {rate:>5g}: {sent} sent, {got} recorded "
                  f"({'no drops' if ok else f'{sent - got} lost'}; {5000 * rate:,.0f} msg/s)")
            if ok:
                best = rate
            else:
                break
        print(f"fastest rate without drops: {best:g} (recorder sustained "
              f"{5000 * best:,.0f} messages/s)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
