"""``twomass bag info``: what a bag holds (storage, duration, start/end, topics), text or JSON.

Counts and times are those of the storage file, read through, not metadata.yaml's
claims; a bag whose metadata.yaml disagrees or whose file is damaged is an error that
says what ``twomass bag repair`` would recover.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path
from typing import Any

import yaml

from twomass_bags.bagio import open_reader
from twomass_bags.health import inspect
from twomass_common.errors import BagError

__all__ = ["MISSED_KEY", "bag_info", "format_info", "missed_samples"]


# custom_data key of metadata.yaml: {topic: samples missed} as JSON (the recorder's).
MISSED_KEY = "twomass.missed"


def _iso(t_ns: int) -> str:
    """UTC wall time of a bag time stamp (simulated runs start at 1970-01-01)."""
    return dt.datetime.fromtimestamp(t_ns / 1e9, tz=dt.UTC).isoformat(timespec="microseconds")


def _storage_identifier(path: Path) -> str:
    try:
        meta = yaml.safe_load((path / "metadata.yaml").read_text())
        return str(meta["rosbag2_bagfile_information"]["storage_identifier"])
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return "unknown"


def bag_info(path: str | Path) -> dict[str, Any]:
    """Storage, timing and topics of a bag as plain data (the ``--json`` document)."""
    p = Path(path)
    health = inspect(p)
    if health.problems:
        raise BagError(f"bag '{p}': {'; '.join(health.problems)}; {health.verdict()}")
    reader = open_reader(p)
    try:
        count = health.total
        start, end = (health.t_min or 0, health.t_max or 0) if count else (0, 0)
        topics = [{"name": c.topic, "type": c.msgtype, "count": health.counts.get(c.topic, 0),
                   "type_hash": c.digest,
                   "serialization_format": getattr(c.ext, "serialization_format", "cdr")}
                  for c in sorted(reader.connections, key=lambda c: c.topic)]
        info: dict[str, Any] = {
            "path": str(p),
            "storage": _storage_identifier(p),
            "compression": (f"{reader.compression_format} ({reader.compression_mode})"
                            if reader.compression_format else
                            ("zstd (chunks)" if _chunk_compressed(p) else "none")),
            "messages": count,
            "duration_s": max(0, end - start) / 1e9,
            "start_ns": start,
            "end_ns": end,
            "start": _iso(start),
            "end": _iso(end),
            "size_bytes": sum(f.stat().st_size for f in p.iterdir() if f.is_file()),
            "topics": topics,
            # Real time: samples the graph published that the recorder never received.
            "missed": missed_samples(p),
        }
    except Exception as exc:
        raise BagError(f"bag '{p}' is unreadable: {exc}") from None
    finally:
        reader.close()
    return info


def missed_samples(path: Path) -> dict[str, int]:
    """The recorder's count of samples it missed per topic (``MISSED_KEY`` in custom_data)."""
    try:
        meta = yaml.safe_load((path / "metadata.yaml").read_text())
        custom = meta["rosbag2_bagfile_information"].get("custom_data") or {}
        got = json.loads(custom.get(MISSED_KEY, "{}"))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, yaml.YAMLError):
        return {}
    return {str(k): int(v) for k, v in got.items()} if isinstance(got, dict) else {}


def _chunk_compressed(path: Path) -> bool:
    """True when an MCAP file of the bag compresses its chunks (no whole-file compression)."""
    from mcap.reader import make_reader

    for f in path.glob("*.mcap"):
        try:
            with f.open("rb") as stream:
                summary = make_reader(stream).get_summary()
            return summary is not None and any(
                c.compression for c in summary.chunk_indexes)
        except Exception:
            return False
    return False


def format_info(info: dict[str, Any]) -> str:
    """The text form, in the spirit of ``ros2 bag info``."""
    mb = info["size_bytes"] / 2**20
    lines = [
        f"Files:        {info['path']}",
        f"Bag size:     {mb:.2f} MiB",
        f"Storage id:   {info['storage']}",
        f"Compression:  {info['compression']}",
        f"Duration:     {info['duration_s']:.3f} s",
        f"Start:        {info['start']} ({info['start_ns']})",
        f"End:          {info['end']} ({info['end_ns']})",
        f"Messages:     {info['messages']}",
        "Topics:",
    ]
    width = max((len(t["name"]) for t in info["topics"]), default=0)
    for t in info["topics"]:
        lines.append(f"  {t['name']:<{width}}  {t['type']:<28}  {t['count']:>9}")
    if not info["topics"]:
        lines.append("  (none)")
    if info.get("missed"):
        lines.append("Missed:       " + ", ".join(f"{t} {n}" for t, n in sorted(
            info["missed"].items())) + " (samples the graph published that the recorder "
            "never received)")
    return "\n".join(lines)
