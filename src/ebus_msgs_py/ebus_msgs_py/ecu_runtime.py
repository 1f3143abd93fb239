"""One ECU's runtime: its application, its CAN bus side and its node_stop rule, without ROS.

Pure (no rclpy). The ECU nodes (`ebus_msgs_py.ecu_node`), the batch engine (ebus_sim) and the
bench MCU (`ebus_mcu.hil`) all drive an ECU application (``ebus_<ecu>/app.py``: ``cycle(n,
t_ns, io_inputs, rx) -> (outputs, frames)``) through this class, so a cycle is the same
everywhere. In cycle ``n`` at ``t_ns``:

1. the CAN receiver has been fed (`receive`) with what the bus delivered; it is polled for
   timeouts at ``rx_now_ns`` (default ``t_ns``);
2. dead (node_stop, ``t_ns >= stop_at_s``): the de-energised outputs and an empty bus cycle,
   or, when ``answer_when_dead`` is off (a realtime bench), the de-energised outputs once (its
   output lines drop as its drivers lose power) and from then on nothing at all (``None``): in
   lockstep a dead ECU keeps answering so the simulator can go on, on a bench it is silent;
3. no io inputs yet (``io_inputs is None``: a realtime ECU that has not heard every line): the
   de-energised outputs and an empty bus cycle;
4. else ``app.cycle``, and its frames through the CanTransmitter (E2E, scenario wire faults).
   A value out of its DBC range (CanEncodeError) is counted in ``encode_errors`` and reported
   to ``log``; that cycle's bus cycle is empty, the run goes on (a real ECU does not stop the
   bus for one bad value; the receivers' E2E timeouts see the gap).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from ebus_msgs_py.can import CanEncodeError
from ebus_msgs_py.canbus import CanReceiver, CanTransmitter, FrameFault
from ebus_msgs_py.e2e import DEFAULT_E2E, E2EParams, E2EReceiveParams, E2EState

DIAG_EVERY_CYCLES = 100  # /diagnostics period (1 s), and at once when the announcement changes
DIAG_OK, DIAG_WARN, DIAG_ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels


def frame_faults(items: Iterable[Mapping[str, Any]]) -> list[FrameFault]:
    """Frame faults from their specs (mappings of FrameFault's fields, as a scenario has them)."""
    return [FrameFault(**item) for item in items]


def parse_frame_faults(text: str) -> list[FrameFault]:
    """Frame faults from a ``can_faults`` JSON parameter (a list of mappings; "" for none)."""
    return frame_faults(json.loads(text)) if text else []


def e2e_params_of(app: Any) -> E2EParams:
    """The E2E thresholds of an app's calibration (its ``params`` inherit E2EReceiveParams: the
    e2e_* block of its params file), else the defaults (test apps without a calibration)."""
    params = getattr(app, "params", None)
    if not isinstance(params, E2EReceiveParams):
        return DEFAULT_E2E
    try:
        return params.e2e()
    except ValueError as exc:
        raise ValueError(f"{getattr(params, 'NODE', 'ecu')}: {exc}") from None


class EcuRuntime:
    """One ECU: ``app`` behind a CanReceiver and a CanTransmitter of DBC node ``dbc_node``.

    ``deenergised``: the app's outputs of a dead (or not yet started) ECU; ``frame_faults``:
    the scenario's wire faults on this ECU's frames; ``stop_at_s``: node_stop time (< 0:
    never); ``log(text)`` receives the message of a frame that could not be encoded.
    """

    def __init__(
        self,
        dbc_node: str,
        app: Any,
        deenergised: Any,
        frame_faults: Sequence[FrameFault] = (),
        stop_at_s: float = -1.0,
        answer_when_dead: bool = True,
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.dbc_node = dbc_node
        self.app = app
        self.deenergised = deenergised
        self.stop_at_s = float(stop_at_s)
        self.answer_when_dead = answer_when_dead
        self.log = log
        self.rx = CanReceiver(dbc_node, e2e=e2e_params_of(app))
        self.tx = CanTransmitter(dbc_node, list(frame_faults))
        self.senders: tuple[str, ...] = self.rx.senders()
        self.counters = {"cycles": 0, "encode_errors": 0}
        self._announced: tuple[int, str] | None = None
        self._lines_dropped = False  # realtime node_stop: de-energised outputs published once
        self.rejected_inputs = 0  # /io messages the node refused (NaN, inf, missing channel)
        self.last_rejected = ""

    def reject(self, why: str) -> None:
        """The node refused an input message (``why`` names the topic and the value): counted
        and announced on /diagnostics; the app never sees it (it keeps the last good one)."""
        self.rejected_inputs += 1
        self.last_rejected = why

    def receive(self, buf: bytes | bytearray | Iterable[int], t_ns: int) -> None:
        """One bus-cycle message of a sender this ECU listens to, received at ``t_ns``."""
        self.rx.receive(buf, t_ns)

    def dead(self, t_ns: int) -> bool:
        return self.stop_at_s >= 0 and t_ns >= self.stop_at_s * 1e9

    def cycle(
        self, n: int, t_ns: int, io_inputs: Any, rx_now_ns: int | None = None
    ) -> tuple[Any, bytes] | None:
        """Cycle ``n`` at ``t_ns`` -> (outputs, this ECU's bus cycle bytes); see the module
        docstring. None: dead and silent (nothing to send, the cycle is not counted)."""
        self.rx.poll(t_ns if rx_now_ns is None else rx_now_ns)
        if self.dead(t_ns):
            if not self.answer_when_dead:
                if self._lines_dropped:
                    return None
                # the moment it dies its output drivers lose power: the /io lines read their
                # de-energised level (once; a realtime plant keeps the last value it got)
                self._lines_dropped = True
                return self.deenergised, b""
            outputs, frames = self.deenergised, {}
        elif io_inputs is None:
            outputs, frames = self.deenergised, {}
        else:
            outputs, frames = self.app.cycle(n, t_ns, io_inputs, self.rx)
        try:
            data = self.tx.cycle(n, frames) if frames else b""
        except CanEncodeError as exc:
            self.counters["encode_errors"] += 1
            if self.log is not None:
                self.log(f"cycle {n}: not sent: {exc}")
            data = b""
        self.counters["cycles"] += 1
        return outputs, data

    def announcement(self, t_ns: int) -> tuple[int, str]:
        """(level, message) of this ECU's /diagnostics status at ``t_ns``: level 0 OK
        ("running"), 1 WARN (a received stream INVALID, the app in its fallback: the BCU's
        friction-only fallback after start-up, or input messages refused), 2 ERROR ("dead
        (node_stop)")."""
        if self.dead(t_ns):
            return DIAG_ERROR, "dead (node_stop)"
        problems = [
            f"{name} invalid ({rx.stream.reason.value})"
            for name, rx in self.rx.frames.items()
            if rx.stream.state is E2EState.INVALID
        ]
        app = self.app.counters() if hasattr(self.app, "counters") else {}
        if app.get("fallback_active") and app.get("fallback_entries", 0) > 0:
            problems.insert(0, "fallback: friction_only ABS, no regen")
        if self.rejected_inputs:
            problems.append(f"rejected {self.rejected_inputs} inputs (last: {self.last_rejected})")
        if problems:
            return DIAG_WARN, "; ".join(problems)
        return DIAG_OK, "running"

    def diagnostics_due(self, n: int, t_ns: int) -> bool:
        """Whether cycle ``n`` publishes /diagnostics: every ``DIAG_EVERY_CYCLES`` cycles and
        in the cycle the announcement changes (a fallback or an INVALID stream is announced
        at once, and so is the recovery). Call once per cycle, after `cycle`."""
        now = self.announcement(t_ns)
        changed = self._announced is not None and now != self._announced
        self._announced = now
        return changed or n % DIAG_EVERY_CYCLES == 0

    def diagnostic_values(self) -> dict[str, float]:
        """Counters of the runtime, the receivers, the wire faults and the app."""
        values: dict[str, float] = dict(self.counters)
        for name, rxf in self.rx.frames.items():
            st = rxf.stream
            values[f"e2e_errors.{name}"] = st.errors  # corrupt or out-of-sequence frames
            values[f"e2e_lost.{name}"] = st.lost  # frame slots without a (new) frame
            values[f"e2e_state.{name}"] = int(st.state)  # 0 nodata 1 init 2 valid 3 invalid
            values[f"e2e_invalid.{name}"] = st.invalid_entries  # times the stream went INVALID
        values["frames_dropped_by_fault"] = self.tx.dropped
        return values | self.app.counters()
