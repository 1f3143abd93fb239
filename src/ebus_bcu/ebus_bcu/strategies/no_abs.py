"""``no_abs``: reference only: every valve inflates (driver pressure through), no motor request."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu.laws.rule_based import RB_NORMAL
from ebus_bcu.records import N_WHEELS, REQUEST_NONE
from ebus_bcu.rows import (
    CM_ABS_ACTIVE,
    CM_RB_PHASE,
    CMD_MOTOR_REQUEST,
    CMD_REQUEST_MODE,
    CMD_TORQUE_TARGET,
    CMD_VALVE_OVERRIDE,
    NONE,
)
from ebus_bcu.strategies.base import command_on_rows
from ebus_msgs_py.constants import VALVE_INFLATE

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Command, ControlMemory, Estimate, Supervision


class NoAbs:
    """Wheels may lock; kept in a fault too (the reference has no ABS to fall back to)."""

    name = "no_abs"

    def command(
        self,
        est: Estimate,
        sup: Supervision,
        inputs: BcuInputs,
        memory: ControlMemory,
        p: BcuParams,
    ) -> tuple[ControlMemory, Command]:
        return command_on_rows(no_abs_row, est, sup, inputs, memory, p)


def no_abs_row(y: Any, at: int, est: Any, sup: Any, u: Any, p: BcuParams, cmd: Any) -> None:
    """One cycle of no_abs on the rows (strategies/base.py): no ABS, every valve inflates."""
    for i in range(N_WHEELS):
        y[at + CM_ABS_ACTIVE + i] = 0.0
        y[at + CM_RB_PHASE + i] = float(RB_NORMAL)
        cmd[CMD_TORQUE_TARGET + i] = NONE
        cmd[CMD_VALVE_OVERRIDE + i] = float(VALVE_INFLATE)
    cmd[CMD_MOTOR_REQUEST] = 0.0
    cmd[CMD_REQUEST_MODE] = float(REQUEST_NONE)
