"""VCU application layer (pure, no rclpy): one bus cycle from plain inputs and the CanReceiver.

The VCU node and the batch engine both call `VcuApp.cycle` (docs/INTERFACES.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ebus_msgs_py import rows
from ebus_msgs_py.rows import StepRows
from ebus_vcu import vcu
from ebus_vcu.params import VcuParams
from ebus_vcu.vcu import (
    BRAKE_AT,
    BRAKE_DEMAND_FRAME,
    INPUT_SIZE,
    OUTPUT_SIZE,
    REGEN_AT,
    REGEN_FRAME,
    VS_REJECTED,
    VcuOutputs,
    VcuState,
    initial_state,
    outputs_of,
    put_inputs,
)


@dataclass(frozen=True)
class VcuIoInputs:
    """/io/pedal: pedal travel 0..1 and road-wheel steering angle rad (JointState position)."""

    pedal: float
    steer_rad: float = 0.0


@dataclass(frozen=True)
class VcuIoOutputs:
    """The VCU drives no /io line; it talks CAN only."""


#: What the VCU's (absent) /io lines read when it is dead (node_stop): nothing.
DEENERGISED = VcuIoOutputs()


class VcuApp:
    """Holds the VCU state between cycles, as its row (`VcuState`'s; ``state`` gives the
    record). The step runs compiled (numpy rows) when ``ebus_msgs_py.kernels.available()`` as
    the app is built, else interpreted (lists), with the same results."""

    def __init__(self, params: VcuParams) -> None:
        self.params = params
        self._rows = StepRows(
            vcu.KERNEL, vcu.warm, initial_state(params), params, INPUT_SIZE, OUTPUT_SIZE
        )
        self.compiled = self._rows.compiled
        self._last: list[float] | None = None  # the outputs row of the last cycle

    @property
    def state(self) -> VcuState:
        """The VCU's state after the last cycle (a record built from its row)."""
        return rows.from_row(VcuState, self._rows.x)

    @property
    def last(self) -> VcuOutputs | None:
        """The outputs of the last cycle (None before the first)."""
        return None if self._last is None else outputs_of(self._last)

    def cycle(
        self, n: int, t_ns: int, inputs: VcuIoInputs, rx: Any
    ) -> tuple[VcuIoOutputs, dict[str, dict[str, float]]]:
        """Cycle ``n`` at ``t_ns``; ``rx`` is the VCU's CanReceiver, fed and polled."""
        bms, bcu, mcu = rx["BMS_Status"], rx["BCU_Status"], rx["MCU_Status"]
        u = self._rows.u
        put_inputs(
            u, inputs.pedal, bms.values, bms.status, bcu.values, bcu.status, mcu.values, mcu.status
        )
        o = self._rows.run()
        self._last = o
        frames = {
            BRAKE_DEMAND_FRAME: {name: o[i] for name, i in BRAKE_AT},
            REGEN_FRAME: {name: o[i] for name, i in REGEN_AT},
        }
        return DEENERGISED, frames

    def counters(self) -> dict[str, float]:
        return {"rejected_pedal": int(self._rows.x[VS_REJECTED])}
