"""rosbag2 bag directories: our MCAP recording with the ``metadata.yaml`` rosbag2 keeps beside it.

``ebus record --bag-dir DIR`` records to ``DIR/DIR_0.mcap`` (the name rosbag2 gives its first
file) and, once the file is closed, writes ``DIR/metadata.yaml`` the way rosbag2 on Jazzy does
(version 9, storage ``mcap``): every topic with its type, ``cdr``, its offered QoS as a list,
its type description hash (RIHS01, from the message package's type description JSON) and
message count; start time and duration (simulated time, as the log times); the one file. So
``ros2 bag info DIR`` and ``ros2 bag play DIR`` take the directory as their own; the MCAP inside
stays an ordinary recording (`ebus report`, `ebus replay`, Foxglove).
"""

from __future__ import annotations

import json
import os
from functools import cache
from pathlib import Path
from typing import Any

import yaml

from ebus_sim.recording.layout import EBUS_METADATA, MESSAGE_ENCODING, McapFileError

BAG_VERSION = 9  # rosbag2's metadata version on Jazzy
ROS_DISTRO = "jazzy"
METADATA_FILE = "metadata.yaml"


def bag_file(bag_dir: str | os.PathLike) -> Path:
    """The MCAP file of a bag directory: ``DIR/DIR_0.mcap``."""
    bag_dir = Path(bag_dir)
    return bag_dir / f"{bag_dir.name}_0.mcap"


def prepare_bag_dir(bag_dir: str | os.PathLike, force: bool = False) -> Path:
    """Create ``bag_dir`` (refusing one that holds anything unless ``force``: then its bag
    files are replaced); returns the MCAP path to record to."""
    bag_dir = Path(bag_dir)
    if bag_dir.exists() and not bag_dir.is_dir():
        raise McapFileError(f"--bag-dir {bag_dir}: exists and is not a directory")
    if bag_dir.is_dir() and any(bag_dir.iterdir()):
        if not force:
            raise McapFileError(f"--bag-dir {bag_dir}: not empty (use --force to overwrite)")
        for old in (bag_dir / METADATA_FILE, bag_file(bag_dir)):
            old.unlink(missing_ok=True)
    try:
        bag_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise McapFileError(f"--bag-dir {bag_dir}: cannot create: {exc.strerror}") from None
    return bag_file(bag_dir)


@cache
def type_description_hash(type_name: str) -> str:
    """The RIHS01 hash of ``pkg/msg/Name`` from its package's type description JSON ("" if the
    installed package ships none)."""
    from ebus_sim.recording.schemas import _share_dirs

    pkg, _, name = type_name.split("/")
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.json"
        if path.is_file():
            doc = json.loads(path.read_text(encoding="utf-8"))
            for entry in doc.get("type_hashes", []):
                if entry.get("type_name") == type_name:
                    return entry["hash_string"]
    return ""


def bag_metadata(bag_dir: str | os.PathLike) -> dict[str, Any]:
    """The metadata.yaml content for the MCAP file of ``bag_dir`` (read to its last complete
    record, so a recording cut short still gets a bag that plays what it holds)."""
    from mcap.reader import make_reader

    from ebus_sim.recording.reader import ReadReport, iter_messages

    mcap = bag_file(bag_dir)
    report = ReadReport(str(mcap))  # channels, types, metadata records; raises for a non-MCAP
    first = last = None
    for m in iter_messages(mcap, decode=False, report=report):
        first = m.log_time_ns if first is None else min(first, m.log_time_ns)
        last = m.log_time_ns if last is None else max(last, m.log_time_ns)
    qos = {}
    with mcap.open("rb") as fh:
        try:
            summary = make_reader(fh).get_summary()
        except Exception:  # a cut file has no summary: QoS stays unknown
            summary = None
        if summary is not None:
            for ch in summary.channels.values():
                qos[ch.topic] = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "")) or []
    start, duration = first or 0, (last - first) if first is not None else 0
    counts = {topic: report.counts.get(topic, 0) for topic in report.types}
    total = sum(counts.values())
    ebus = report.metadata.get(EBUS_METADATA, {})
    info = {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic,
                    "type": type_name,
                    "serialization_format": MESSAGE_ENCODING,
                    "offered_qos_profiles": qos.get(topic, []),
                    "type_description_hash": type_description_hash(type_name),
                },
                "message_count": counts[topic],
            }
            for topic, type_name in report.types.items()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [mcap.name],
        "files": [
            {
                "path": mcap.name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": total,
            }
        ],
        "custom_data": {f"ebus.{k}": str(ebus[k]) for k in ("strategy", "version") if ebus.get(k)}
        or {"ebus.version": "unknown"},
        "ros_distro": ROS_DISTRO,
    }
    return {"rosbag2_bagfile_information": info}


def write_bag_metadata(bag_dir: str | os.PathLike) -> Path:
    """Write ``bag_dir/metadata.yaml`` for its MCAP file; returns its path."""
    path = Path(bag_dir) / METADATA_FILE
    path.write_text(yaml.safe_dump(bag_metadata(bag_dir), sort_keys=False), encoding="utf-8")
    return path
