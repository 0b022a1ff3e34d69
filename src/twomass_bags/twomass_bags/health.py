"""What a bag really holds, checked against what its ``metadata.yaml`` claims.

``bag info``, ``bag repair`` and ``needs_repair`` share this: the storage file is read
through (MCAP with the damage-tolerant scan of ``salvage``, sqlite3 row by row), the
messages per topic are counted, and every disagreement with ``metadata.yaml`` (missing,
unparsable, other counts or topics) or damage in the file is a problem that names what
``twomass bag repair`` would recover.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from twomass_bags.salvage import Damage, McapScan
from twomass_bags.sqlitescan import SqliteScan, plain_file
from twomass_common.errors import BagError

__all__ = ["Health", "fmt_s", "inspect", "read_metadata", "storage_file"]


def storage_file(bag: Path) -> tuple[str, Path]:
    """The one storage file of a bag folder and its storage name."""
    if not bag.exists():
        raise BagError(f"bag '{bag}' does not exist")
    if not bag.is_dir():
        raise BagError(f"'{bag}' is not a rosbag2 bag: expected a bag folder")
    found = [(s, f) for s, ext in (("mcap", "*.mcap"), ("sqlite3", "*.db3"),
                                   ("sqlite3", "*.db3.zstd"))
             for f in sorted(bag.glob(ext))]
    if not found:
        raise BagError(f"'{bag}' is not a rosbag2 bag: no .mcap, .db3 or .db3.zstd file in "
                       "it")
    if len(found) > 1:
        raise BagError(f"bag '{bag}' has {len(found)} storage files (expected one; split "
                       "bags are not repaired)")
    return found[0]


def read_metadata(bag: Path) -> tuple[dict[str, Any] | None, str | None]:
    """``rosbag2_bagfile_information`` of metadata.yaml, or None and why it is unusable."""
    f = bag / "metadata.yaml"
    if not f.exists():
        return None, "no metadata.yaml (a killed recorder leaves none)"
    try:
        doc = yaml.safe_load(f.read_text())
        info = doc["rosbag2_bagfile_information"]
        if not isinstance(info, dict):
            raise TypeError
        for t in info.get("topics_with_message_count") or []:
            str(t["topic_metadata"]["name"])
            int(t["message_count"])
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return None, "metadata.yaml is corrupt"
    return info, None


def metadata_counts(info: dict[str, Any]) -> dict[str, int]:
    """Messages per topic as metadata.yaml states them."""
    return {str(t["topic_metadata"]["name"]): int(t["message_count"])
            for t in info.get("topics_with_message_count") or []}


def fmt_s(t_ns: int | None) -> str:
    """A bag time in seconds for messages (``?`` when unknown)."""
    return "?" if t_ns is None else f"{t_ns / 1e9:.3f}"


@dataclass
class Health:
    """Messages per topic that a reader really gets, and what is wrong with the bag."""

    path: Path
    storage: str
    file: Path
    counts: dict[str, int] = field(default_factory=dict)
    expected: dict[str, int] | None = None  # from metadata.yaml, else the MCAP summary
    problems: list[str] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)
    topics_by_channel: dict[int, str] = field(default_factory=dict)
    unresolved: int = 0  # messages of channels whose declaration was destroyed
    t_min: int | None = None  # ns, first and last log time actually in the file
    t_max: int | None = None

    @property
    def total(self) -> int:
        """Messages that a repair would keep."""
        return sum(self.counts.values())

    def lost(self) -> dict[str, int]:
        """Messages per topic the bag should hold but that could not be read."""
        if self.expected is None:
            return {}
        return {t: n - self.counts.get(t, 0) for t, n in sorted(self.expected.items())
                if n > self.counts.get(t, 0)}

    def damage_lines(self) -> list[str]:
        """One line per damaged range: where, why, and the time and topics it held."""
        lines = []
        for d in self.damage:
            a, b = d.time_range()
            what = f"{d.unit} {d.start}-{d.end}: {d.reason}"
            if d.lost:
                what += "; lost there: " + ", ".join(
                    f"{self.topics_by_channel.get(c, f'channel {c}')} {n}"
                    for c, n in sorted(d.lost.items()))
            if a is not None and b is not None:
                what += f" (t = {fmt_s(a)} to {fmt_s(b)} s)"
            elif a is not None or b is not None:
                what += f" (after t = {fmt_s(a)} s)" if b is None else \
                    f" (before t = {fmt_s(b)} s)"
            lines.append(what)
        return lines

    def verdict(self) -> str:
        """What ``twomass bag repair`` would make of the bag, in a few words."""
        lost = self.lost()
        if self.expected is not None and not lost:
            return f"'twomass bag repair {self.path}' recovers all {self.total} messages"
        if self.expected is not None:
            exp = sum(self.expected.values())
            return (f"'twomass bag repair {self.path}' recovers {self.total} of {exp} "
                    "messages (lost: " + ", ".join(f"{t} {n}" for t, n in lost.items()) + ")")
        return f"'twomass bag repair {self.path}' recovers {self.total} messages"


def inspect(bag: str | Path) -> Health:
    """Read the whole storage file and compare it with metadata.yaml."""
    path = Path(bag)
    storage, file = storage_file(path)
    h = Health(path, storage, file)
    meta, why = read_metadata(path)
    if storage == "mcap":
        _inspect_mcap(h)
    else:
        _inspect_sqlite(h)
    if meta is None:
        h.problems.append(str(why))
    else:
        stated = metadata_counts(meta)
        if h.expected is None:  # the MCAP summary, written with the data, wins
            h.expected = stated
        rel = [str(p) for p in meta.get("relative_file_paths") or []]
        if rel and rel != [file.name]:
            h.problems.append(f"metadata.yaml names {', '.join(rel)} but the storage file is "
                              f"{file.name}")
        if stated != {t: n for t, n in h.counts.items() if n or t in stated}:
            h.problems.append(f"metadata.yaml says {sum(stated.values())} messages in "
                              f"{len(stated)} topics, the storage file holds {h.total} in "
                              f"{len(h.counts)}")
    return h


def _inspect_mcap(h: Health) -> None:
    scan = McapScan(h.file)
    per: dict[int, int] = {}
    lo, hi = 2**63, -1
    for cid, t, _data in scan.messages():
        per[cid] = per.get(cid, 0) + 1
        lo, hi = min(lo, t), max(hi, t)
    if hi >= 0:
        h.t_min, h.t_max = lo, hi
    h.topics_by_channel = {c.id: c.topic for c in scan.channels.values()}
    for cid, n in per.items():
        topic = h.topics_by_channel[cid]
        h.counts[topic] = h.counts.get(topic, 0) + n
    for c in scan.channels.values():
        h.counts.setdefault(c.topic, 0)
    h.damage = scan.damage
    h.unresolved = sum(scan.unresolved.values())
    if scan.statistics is not None:
        h.expected = {}
        for cid, n in scan.statistics.items():
            topic = h.topics_by_channel.get(cid, f"channel {cid}")
            h.expected[topic] = h.expected.get(topic, 0) + n
    if scan.damage:
        first = scan.damage[0]
        more = f" and {len(scan.damage) - 1} more damaged range(s)" if len(scan.damage) > 1 \
            else ""
        h.problems.append(f"storage file {h.file.name} is damaged at bytes {first.start}-"
                          f"{first.end} ({first.reason}){more}")
    elif not scan.footer:
        h.problems.append(f"storage file {h.file.name} has no MCAP summary and footer "
                          "(a recorder was stopped before closing it)")
    if h.unresolved:
        h.problems.append(f"{h.unresolved} messages belong to channels whose declaration "
                          "was destroyed")


def _inspect_sqlite(h: Health) -> None:
    """Read every row that can be read (``sqlitescan``), damaged pages or not."""
    try:
        with plain_file(h.file) as db:
            scan = SqliteScan(db)
            try:
                names = {tid: t.name for tid, t in scan.topics.items()}
                h.topics_by_channel = dict(names)
                for name in names.values():
                    h.counts.setdefault(name, 0)
                lo, hi = 2**63, -1
                for tid, t, _data in scan.messages():
                    if tid in names:
                        h.counts[names[tid]] += 1
                        lo, hi = min(lo, t), max(hi, t)
                if hi >= 0:
                    h.t_min, h.t_max = lo, hi
            finally:
                scan.close()
    except BagError as exc:
        h.problems.append(str(exc))
        return
    h.damage = scan.damage
    if scan.damage:
        first = scan.damage[0]
        more = f" and {len(scan.damage) - 1} more damaged range(s)" if len(scan.damage) > 1 \
            else ""
        h.problems.append(f"storage file {h.file.name} is damaged: rows {first.start}-"
                          f"{first.end} cannot be read ({first.reason}){more}")
