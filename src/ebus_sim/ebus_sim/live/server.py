"""A Foxglove WebSocket server that advertises topics of the topic table and forwards raw CDR.

What foxglove_bridge does for C++ graphs, built on the Foxglove SDK (foxglove-sdk): one channel
per topic, message encoding ``cdr``, schema encoding ``ros2msg`` with the very schema text our
MCAP files carry (`recording.schemas.message_definition`), every message the raw bytes the graph
published (the 4-byte CDR encapsulation header included, no re-encoding) at its log time, which
is simulated time as in the recording. /clock also drives the server's time (the protocol's
Time capability), so a viewer's "now" is simulated time.

Cheap when nobody watches: a channel without a subscribed client drops a message in the SDK
(docs/FOXGLOVE.md states the cost) and no client can slow the graph: the SDK queues per client
and drops a slow client's oldest messages (``message_backlog_size``). Clients that connect late get every
channel advertised at once; what was sent before they subscribed is not replayed.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

from ebus_msgs_py import topics as T

DEFAULT_PORT = 8765
DEFAULT_HOST = "127.0.0.1"  # localhost only unless asked (--live-host / --host)
SERVER_NAME = "ebus-abs"


class LiveServerError(ValueError):
    """The server cannot start (port in use, unknown host); the message names which."""


def parse_port(text: str) -> int:
    """A TCP port from the command line: 0 (any free port) .. 65535."""
    try:
        port = int(text)
    except ValueError:
        raise ValueError(f"port {text!r}: not a number") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"port {port}: must be 0 (any free port) .. 65535")
    return port


class _Subscriptions:
    """The SDK's ServerListener: which clients hold subscriptions, so a run can wait for its
    viewers."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._by_client: dict[int, int] = {}  # client id -> channels it subscribed to

    def on_subscribe(self, client, channel) -> None:  # called on the SDK's thread
        with self._cond:
            self._by_client[client.id] = self._by_client.get(client.id, 0) + 1
            self._cond.notify_all()

    def on_unsubscribe(self, client, channel) -> None:
        with self._cond:
            left = self._by_client.get(client.id, 0) - 1
            if left > 0:
                self._by_client[client.id] = left
            else:
                self._by_client.pop(client.id, None)

    @property
    def clients(self) -> int:
        return len(self._by_client)

    def wait(self, clients: int, timeout_s: float) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: len(self._by_client) >= clients, timeout=timeout_s)


class LiveServer:
    """Foxglove WebSocket server for ``rows`` (topic-table rows; default: all of them).

    ``port`` 0 picks a free port (`port` tells which). `log` forwards one message; `close`
    stops the server. Raises LiveServerError when it cannot bind.
    """

    def __init__(
        self,
        rows: Iterable[T.Topic] | None = None,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        name: str = SERVER_NAME,
    ) -> None:
        import foxglove
        from foxglove import Capability, Channel, Schema

        from ebus_sim.recording.schemas import message_definition

        self.host = host
        self.rows = tuple(T.TOPIC_TABLE if rows is None else rows)
        self._context = foxglove.Context()  # our own: nothing else logs into these channels
        self._subscriptions = _Subscriptions()
        try:
            self._server = foxglove.start_server(
                name=name,
                host=host,
                port=port,
                capabilities=[Capability.Time],
                server_listener=self._subscriptions,
                context=self._context,
            )
        except RuntimeError as exc:
            reason = str(exc).removeprefix("FoxgloveError: ")
            raise LiveServerError(f"live server on {host}:{port}: {reason}") from None
        self.port = self._server.port
        schemas = {}
        self._channels = {}
        for row in self.rows:
            if row.type not in schemas:
                text = message_definition(row.type).encode("utf-8")
                schemas[row.type] = Schema(name=row.type, encoding="ros2msg", data=text)
            self._channels[row.name] = Channel(
                row.name, message_encoding="cdr", schema=schemas[row.type], context=self._context
            )
        self._clock_topic = T.CLOCK.name

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Forward one message (raw CDR bytes) at ``log_time_ns``; topics not served are ignored."""
        channel = self._channels.get(topic)
        if channel is None:
            return
        channel.log(data, log_time=log_time_ns)
        if topic == self._clock_topic:
            self._server.broadcast_time(log_time_ns)

    @property
    def subscribed_clients(self) -> int:
        """Connected clients that hold at least one subscription right now."""
        return self._subscriptions.clients

    def wait_for_subscribers(
        self,
        clients: int = 1,
        timeout_s: float | None = None,
        stopped: Callable[[], bool] = lambda: False,
    ) -> bool:
        """Block until ``clients`` clients have subscribed to a channel (True), ``timeout_s``
        passed or ``stopped()`` (False)."""
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while not stopped():
            if self._subscriptions.wait(clients, 0.1):
                return True
            if end is not None and time.monotonic() > end:
                return False
        return False

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
