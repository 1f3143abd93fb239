"""The live server of a run: in the run's process (`ebus run --live`) or as an `ebus live`
process next to the node processes (`ebus run --processes --live`, `ebus launch --live`)."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ebus_sim.live.server import DEFAULT_HOST, DEFAULT_PORT, LiveServer, LiveServerError

READY = "forwarding"  # the word of `ebus live`'s ready line
START_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class LiveOptions:
    """``--live [PORT]``, ``--live-host``, ``--live-wait`` of a run."""

    port: int = DEFAULT_PORT
    host: str = DEFAULT_HOST
    wait: int = 0  # start the run once this many clients have subscribed (0: at once)


def announce(server: LiveServer, what: str) -> None:
    print(
        f"ebus live: Foxglove WebSocket server on {server.url} ({what}); in Foxglove: "
        f"Open connection > Foxglove WebSocket > {server.url}",
        file=sys.stderr,
        flush=True,
    )


def wait_for_viewers(server: LiveServer, clients: int) -> None:
    what = "a Foxglove client" if clients == 1 else f"{clients} Foxglove clients"
    print(f"ebus live: waiting for {what} to subscribe", file=sys.stderr, flush=True)
    server.wait_for_subscribers(clients)


@contextmanager
def live_writer(options: LiveOptions, out: Path, metadata: Mapping[str, str]) -> Iterator[object]:
    """A LiveWriter to ``out`` (with the run's ``ebus`` metadata) and its server, for the
    in-process recorder; both closed at exit."""
    from ebus_sim.live.forward import LiveWriter

    with LiveServer(host=options.host, port=options.port) as server:
        announce(server, "this run")
        if options.wait:
            wait_for_viewers(server, options.wait)
        writer = LiveWriter(out, server)
        try:
            writer.add_ebus_metadata(**dict(metadata))
            yield writer
        finally:
            writer.close()


def live_command(options: LiveOptions, lockstep: bool) -> list[str]:
    """The `ebus live` process of a multi-process run."""
    cmd = [sys.executable, "-m", "ebus_sim.cli", "live", "--port", str(options.port)]
    cmd += ["--host", options.host]
    if options.wait:
        cmd += ["--wait-client", str(options.wait)]
    return [*cmd, "--lockstep"] if lockstep else cmd


def start_live_process(
    options: LiveOptions, lockstep: bool, env: Mapping[str, str]
) -> subprocess.Popen:
    """Start `ebus live` and return once it has subscribed to the graph's topics (its ready
    line); its other lines go on to this process's stderr. Raises LiveServerError with its last
    words if it exits first (a busy port, a bad host)."""
    proc = subprocess.Popen(
        live_command(options, lockstep), env=dict(env), stderr=subprocess.PIPE, text=True
    )
    lines: list[str] = []
    deadline = None if options.wait else time.monotonic() + START_TIMEOUT_S
    while deadline is None or time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        sys.stderr.write(line)
        lines.append(line)
        if line.startswith(f"ebus live: {READY}"):
            _pass_on(proc)
            return proc
    proc.kill()
    proc.wait()
    last = lines[-1].strip() if lines else "no output"
    raise LiveServerError(f"the live server did not start: {last}")


def _pass_on(proc: subprocess.Popen) -> None:
    """Copy the process's further stderr lines to ours (a thread: its pipe must not fill)."""
    import threading

    def copy() -> None:
        for line in proc.stderr:
            sys.stderr.write(line)

    threading.Thread(target=copy, daemon=True).start()
