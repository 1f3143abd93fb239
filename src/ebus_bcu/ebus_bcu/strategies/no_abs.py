"""``no_abs``: reference only: every valve inflates (driver pressure through), no motor request."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from ebus_bcu.laws.rule_based import RB_NORMAL
from ebus_bcu.records import N_WHEELS, REQUEST_NONE, Command, ControlMemory
from ebus_msgs_py.constants import VALVE_INFLATE

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Estimate, Supervision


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
        memory = replace(memory, abs_active=(False,) * N_WHEELS, rb_phase=(RB_NORMAL,) * N_WHEELS)
        return memory, Command((None,) * N_WHEELS, (VALVE_INFLATE,) * N_WHEELS, 0.0, REQUEST_NONE)
