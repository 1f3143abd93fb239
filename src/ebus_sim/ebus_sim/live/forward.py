"""Writers the MCAP recorder (`recording.recorder.Recorder`) writes through to a LiveServer.

The recorder already receives every topic raw and knows each message's log time (header stamp,
lockstep cycle, /clock), so the live view is fed from the recorder, not by a second set of
subscriptions: no extra DDS delivery per message, and a viewer sees exactly what is recorded.

- `LiveWriter`: the run's MCAP file and the live server (``ebus run --live``);
- `LiveOnlyWriter`: the live server alone, no file (``ebus live`` attached to a graph).
"""

from __future__ import annotations

import os
from typing import Any

from ebus_sim.live.server import LiveServer
from ebus_sim.recording.writer import McapWriter


class LiveWriter(McapWriter):
    """An McapWriter that also forwards every message it writes to ``server``."""

    def __init__(self, path: str | os.PathLike, server: LiveServer, **kwargs: Any) -> None:
        super().__init__(path, **kwargs)
        self.live = server

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        super().write(topic, data, log_time_ns, publish_time_ns)
        self.live.log(topic, data, log_time_ns)


class LiveOnlyWriter(McapWriter):
    """The recorder's writer interface with no file behind it: messages go to ``server`` only.

    Deliberately does not call McapWriter.__init__ (that opens a file); it keeps the attributes
    the recorder reads (``counts``) and overrides every method that would touch the file.
    """

    def __init__(self, server: LiveServer) -> None:
        self.live = server
        self.path = None
        self.counts: dict[str, int] = {}
        self.first_log_time_ns: int | None = None
        self.last_log_time_ns: int | None = None
        self._closed = False

    def add_topic(self, name: str, type_name: str, qos: Any = None) -> int:
        self.counts.setdefault(name, 0)
        return 0

    def add_metadata(self, name: str, data: Any) -> None:
        pass  # nothing to store: a live view has no metadata records

    def add_ebus_metadata(self, *args: Any, **kwargs: Any) -> None:
        pass

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        self.live.log(topic, data, log_time_ns)
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if self.first_log_time_ns is None:
            self.first_log_time_ns = log_time_ns
        self.last_log_time_ns = log_time_ns

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._closed = True
