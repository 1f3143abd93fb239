"""MCU application layer (pure, no rclpy): one bus cycle from plain inputs and the CanReceiver.

The MCU node and the batch engine both call `McuApp.cycle`, so they compute the same numbers
(docs/INTERFACES.md, "ECU application layer").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ebus_mcu import mcu
from ebus_mcu.mcu import (
    BMS_FRAME,
    INPUT_SIZE,
    MS_INVALID,
    MS_REJECTED,
    O_FAULT_FLAGS,
    O_TORQUE,
    OUTPUT_SIZE,
    REQUEST_FRAME,
    STATUS_AT,
    STATUS_FRAME,
    McuOutputs,
    McuState,
    initial_state,
    outputs_of,
    put_inputs,
)
from ebus_mcu.params import McuParams
from ebus_msgs_py import rows
from ebus_msgs_py.rows import StepRows


@dataclass(frozen=True)
class McuIoInputs:
    """/io/motor: resolver speed (rad/s, positive forward) and torque estimate (N m)."""

    motor_speed_rad_s: float
    motor_torque_nm: float


@dataclass(frozen=True)
class McuIoOutputs:
    """/io/motor_torque_cmd: shaft torque command (N m, positive drives)."""

    torque_cmd_nm: float


#: What the torque command line reads when the MCU is dead (node_stop): no torque.
DEENERGISED = McuIoOutputs(0.0)


class McuApp:
    """Holds the MCU state between cycles, as its row (`McuState`'s; ``state`` gives the
    record). The step runs compiled (numpy rows) when ``ebus_msgs_py.kernels.available()`` as
    the app is built, else interpreted (lists), with the same results."""

    def __init__(self, params: McuParams) -> None:
        self.params = params
        self._rows = StepRows(
            mcu.KERNEL, mcu.warm, initial_state(params), params, INPUT_SIZE, OUTPUT_SIZE
        )
        self.compiled = self._rows.compiled
        self._last: list[float] | None = None  # the outputs row of the last cycle

    @property
    def state(self) -> McuState:
        """The MCU's state after the last cycle (a record built from its row)."""
        return rows.from_row(McuState, self._rows.x)

    @property
    def last(self) -> McuOutputs | None:
        """The outputs of the last cycle (None before the first)."""
        return None if self._last is None else outputs_of(self._last)

    def cycle(
        self, n: int, t_ns: int, inputs: McuIoInputs, rx: Any
    ) -> tuple[McuIoOutputs, dict[str, dict[str, float]]]:
        """Cycle ``n`` at ``t_ns``; ``rx`` is the MCU's CanReceiver, fed and polled."""
        request, bms, u = rx[REQUEST_FRAME], rx[BMS_FRAME], self._rows.u
        put_inputs(
            u,
            request.values,
            request.status,
            bms.values,
            bms.status,
            inputs.motor_speed_rad_s,
            inputs.motor_torque_nm,
        )
        o = self._rows.run()
        self._last = o
        return McuIoOutputs(o[O_TORQUE]), {STATUS_FRAME: {name: o[i] for name, i in STATUS_AT}}

    def counters(self) -> dict[str, float]:
        """Diagnostic counters of the control law."""
        x, o = self._rows.x, self._last
        return {
            "rejected_requests": int(x[MS_REJECTED]),
            "invalid_request_cycles": int(x[MS_INVALID]),
            "fault_flags": int(o[O_FAULT_FLAGS]) if o else 0,
        }
