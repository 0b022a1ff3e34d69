#!/bin/sh
# Rebuild the reference bags of bags/ (see bags/README.md). Run from the repository root.
set -e
TW=${TWOMASS:-.venv/bin/twomass}
rm -rf bags/step_kalman.bag bags/testing_rig.bag
"$TW" simulate --scenario step --plant clean --estimators kalman --out bags/step_kalman.bag
"$TW" simulate --scenario testing --plant rig --out bags/testing_rig.bag
# A bag as a killed recorder leaves it (no metadata.yaml, cut after a flush): for 'bag repair'.
rm -rf bags/killed_recorder.bag
.venv/bin/python - <<'PY'
import os
from rosbags.rosbag2 import Reader
from twomass_bags.writer import BagRecorder
rec = BagRecorder("bags/killed_recorder.bag", flush_period=3600)
with Reader("bags/step_kalman.bag") as r:
    for c in r.connections:
        rec.add(c.topic, c.msgtype)
    for i, (c, t, raw) in enumerate(r.messages()):
        rec.write(c.topic, t, bytes(raw))
        if i == 3000:
            rec.flush()  # what the recorder does every 0.5 s
os._exit(0)  # like SIGKILL: the open chunk, the index and metadata.yaml are never written
PY
