"""Supervision stage of the BCU step: MCU / CAN faults, the friction-only fallback, and the
motor shaft torque the strategy may request this cycle.

The links are judged by the receivers' E2E state machines (ebus_msgs_py.e2e.E2EStream,
docs/FAULTS.md): an isolated lost or corrupt frame leaves its stream VALID (the last good values
bridge it, regen goes on); a sustained loss or corruption makes it INVALID. An MCU_Status stream
that is not VALID (``mcu_valid`` False) or reports a request fault (FaultFlags bits 0-2: the MCU
lost or refused our requests), or a VCU stream that is not VALID, sets the regen request to 0
and switches to ``friction_only`` in the same cycle; ``no_abs`` stays ``no_abs``. The fallback
is announced on BCU_Status (FallbackActive, FaultMcu, FaultVcu) and /diagnostics. It ends by
itself once the links have been VALID again for ``mcu_recovery_s``, in ABS too (the strategy
resumes with its memory: regen is dropped only while its inputs are untrustworthy). Until both
links were valid once, start-up is not waited for.

Shaft torque sign: + drives, - regenerative braking.

The stage is written once, in numba's subset of Python (ebus_msgs_py.kernels), on flat rows
(ebus_bcu.rows): `supervise_row` reads the `SupervisorState` row (``SV_*``) and the `BcuInputs`
row (``U_*``) and writes the new state and the `Supervision` row (``SUP_*``, the strategy as its
DBC code); `supervise` is its record API (rows packed, the row function run interpreted,
records unpacked).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu import rows
from ebus_bcu.records import Supervision, SupervisorState
from ebus_bcu.rows import (
    SUP_FALLBACK,
    SUP_FAULT_MCU,
    SUP_FAULT_VCU,
    SUP_SHAFT_MAX,
    SUP_SHAFT_MIN,
    SUP_STRATEGY,
    SV_ENTRIES,
    SV_FALLBACK,
    SV_LINKS_SEEN,
    SV_MCU_OK,
    U_AVAIL_DRIVE,
    U_AVAIL_REGEN,
    U_FAULT_FLAGS,
    U_MCU_VALID,
    U_REGEN_ALLOWANCE,
    U_REGEN_ALLOWANCE_VALID,
    U_REGEN_ENABLE,
    U_VCU_DEMAND_VALID,
)
from ebus_bcu.strategies.no_abs import NoAbs
from ebus_bcu.strategy_names import FALLBACK_STRATEGY, STRATEGIES

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs

MCU_REQUEST_FAULT_BITS = 0b0111  # FaultFlags bit0 timeout, bit1 E2E, bit2 out of range
#: DBC codes (strategy_names.STRATEGIES) of the fallback strategy and of no_abs
FALLBACK_CODE = STRATEGIES.index(FALLBACK_STRATEGY)
NO_ABS_CODE = STRATEGIES.index(NoAbs.name)


def supervise(
    state: SupervisorState, inp: BcuInputs, abs_was_active: bool, p: BcuParams
) -> tuple[SupervisorState, Supervision]:
    """One cycle; ``abs_was_active``: any wheel in ABS last cycle (kept for the interface: the
    fallback may end in ABS since the E2E state machine judges the links). `supervise_row` on
    the records."""
    x = rows.to_row(state)
    y = list(x)
    sup = [0.0] * rows.SUPERVISION_SIZE
    supervise_row(x, y, 0, rows.to_row(inp), abs_was_active, rows.params_view(p, False)[0], sup)
    return rows.from_row(SupervisorState, y), rows.from_row(Supervision, sup)


def shaft_limits(u: Any, regen_ok: bool) -> tuple[float, float]:
    """(most negative, most positive) shaft torque the MCU and VCU allow this cycle (``u``: the
    `BcuInputs` row)."""
    if u[U_MCU_VALID] == 0.0:
        return 0.0, 0.0
    regen = 0.0
    if regen_ok:
        regen = max(0.0, min(u[U_REGEN_ALLOWANCE], u[U_AVAIL_REGEN]))
    return -regen, max(0.0, u[U_AVAIL_DRIVE])


def supervise_row(
    x: Any, y: Any, at: int, u: Any, abs_was_active: bool, p: BcuParams, sup: Any
) -> None:
    """One cycle (module docstring) on rows: the `SupervisorState` at offset ``at`` of row ``x``
    (last cycle's) to the new one at ``at`` of ``y``; ``u`` the `BcuInputs` row; ``p`` the
    parameters' view; the `Supervision` row written to ``sup``."""
    mcu_valid = u[U_MCU_VALID] != 0.0
    flags = int(u[U_FAULT_FLAGS]) & MCU_REQUEST_FAULT_BITS
    fault_mcu = (not mcu_valid) or flags != 0
    allowance_valid = u[U_REGEN_ALLOWANCE_VALID] != 0.0
    fault_vcu = not (u[U_VCU_DEMAND_VALID] != 0.0 and allowance_valid)
    faulty = fault_mcu or fault_vcu
    was_fallback = x[at + SV_FALLBACK] != 0.0
    was_seen = x[at + SV_LINKS_SEEN] != 0.0
    mcu_ok_s = 0.0 if faulty else x[at + SV_MCU_OK] + p.cycle_s
    links_seen = was_seen or not faulty
    fallback = was_fallback or faulty
    recovered = mcu_ok_s >= p.mcu_recovery_s or not was_seen
    if fallback and not faulty and recovered:
        fallback = False
    entered = fallback and not was_fallback and was_seen
    strategy = p.strategy_code
    if fallback and strategy != NO_ABS_CODE:
        strategy = FALLBACK_CODE
    regen_ok = not fallback and u[U_REGEN_ENABLE] != 0.0 and allowance_valid and mcu_valid
    shaft_lo, shaft_hi = shaft_limits(u, regen_ok)
    if fallback:
        shaft_lo, shaft_hi = 0.0, 0.0
    y[at + SV_FALLBACK] = 1.0 if fallback else 0.0
    y[at + SV_MCU_OK] = mcu_ok_s
    y[at + SV_LINKS_SEEN] = 1.0 if links_seen else 0.0
    y[at + SV_ENTRIES] = x[at + SV_ENTRIES] + (1.0 if entered else 0.0)
    sup[SUP_FAULT_MCU] = 1.0 if fault_mcu else 0.0
    sup[SUP_FAULT_VCU] = 1.0 if fault_vcu else 0.0
    sup[SUP_FALLBACK] = 1.0 if fallback else 0.0
    sup[SUP_STRATEGY] = float(strategy)
    sup[SUP_SHAFT_MIN] = shaft_lo
    sup[SUP_SHAFT_MAX] = shaft_hi
