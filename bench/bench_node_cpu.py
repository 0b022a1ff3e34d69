"""Where a real-time graph's CPU goes: each node's share of a core and its context switches.

Launches ``twomass launch --mode realtime --keep-running`` (default: ``closed_loop``,
plant, reference, controller and, with ``--record``, the recorder), waits until the
run is connected and past its start, then reads /proc over ``--seconds`` s: per node
process its CPU share (user + system), and per thread its context switches a second
(voluntary and not) and its CPU. The threads tell the executor's wake-ups (the node's
main thread) from Fast DDS's own (``dds.shm.*`` receives, ``dds.ev.*`` runs the timed
events). Repeat it, or alternate two variants: the figures scatter by 10-20 % from run
to run on a shared 2-core machine.

    .venv/bin/python bench/bench_node_cpu.py [--record] [--seconds 8] [--runs 1]
        [-- EXTRA LAUNCH ARGUMENTS]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TWOMASS = Path(sys.executable).with_name("twomass")
HZ = os.sysconf("SC_CLK_TCK")
SETTLE = 1.5  # s after "connected" before measuring: the run under way


def _threads(pid: int) -> dict[str, tuple[str, int, int]]:
    """Per thread of ``pid``: (name, context switches, CPU ticks) so far."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = (task / "comm").read_text().strip()
            status = (task / "status").read_text()
            stat = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:  # a thread that just ended
            continue
        switches = sum(int(status.split(key)[1].split()[0])
                       for key in ("\nvoluntary_ctxt_switches:", "nonvoluntary_ctxt_switches:"))
        out[task.name] = (name, switches, int(stat[11]) + int(stat[12]))
    return out


def measure(seconds: float, record: bool, extra: list[str], domain: int) -> None:
    """One launch: print each node's CPU share, switches a second and busiest threads."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(domain))
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(TWOMASS), "launch", "--scenario", "closed_loop", "--mode", "realtime",
               "--keep-running", *(["--record", f"{tmp}/bag"] if record else []), *extra]
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        assert proc.stdout is not None
        pids: dict[str, int] = {}
        for line in proc.stdout:
            if "twomass launch: started /" in line:
                name = line.split("started ")[1].split()[0]
                pids[name] = int(line.rsplit("pid ", 1)[1].rstrip(")\n"))
            if "connected" in line:
                break
        else:
            sys.exit(f"bench_node_cpu: the graph did not come up ({' '.join(cmd)})")
        time.sleep(SETTLE)
        before = {n: _threads(p) for n, p in pids.items()}
        t0 = time.monotonic()
        time.sleep(seconds)
        after = {n: _threads(p) for n, p in pids.items()}
        dt = time.monotonic() - t0
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    load = os.getloadavg()[0]
    print(f"closed_loop, real time, {seconds:g} s, load average {load:.1f}")
    for name in pids:
        rows = [(thr, (sw - before[name][t][1]) / dt, (cpu - before[name][t][2]) / HZ / dt)
                for t, (thr, sw, cpu) in after[name].items() if t in before[name]]
        cpu = 100 * sum(r[2] for r in rows)
        switches = sum(r[1] for r in rows)
        busiest = ", ".join(f"{thr} {sw:.0f}/s {100 * c:.0f} %"
                            for thr, sw, c in sorted(rows, key=lambda r: -r[1])[:3])
        print(f"  {name:24s} {cpu:5.1f} % of a core, {switches:5.0f} switches/s ({busiest})")


def main() -> None:
    """Parse the options; one measurement per run."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="measured span (default 8)")
    ap.add_argument("--runs", type=int, default=1, help="launches, one after the other")
    ap.add_argument("--record", action="store_true", help="with the recorder")
    ap.add_argument("extra", nargs="*", help="more launch arguments (after --)")
    args = ap.parse_args()
    domain = int(os.environ.get("ROS_DOMAIN_ID", str(os.getpid() % 100 + 100)))
    for _ in range(args.runs):
        measure(args.seconds, args.record, args.extra, domain)


if __name__ == "__main__":
    main()
