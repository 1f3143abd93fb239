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
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ebus_bcu.records import Supervision, SupervisorState
from ebus_bcu.strategies.no_abs import NoAbs
from ebus_bcu.strategy_names import FALLBACK_STRATEGY

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs

MCU_REQUEST_FAULT_BITS = 0b0111  # FaultFlags bit0 timeout, bit1 E2E, bit2 out of range


def shaft_limits(inp: BcuInputs, regen_ok: bool) -> tuple[float, float]:
    """(most negative, most positive) shaft torque the MCU and VCU allow this cycle."""
    if not inp.mcu_valid:
        return 0.0, 0.0
    regen = 0.0
    if regen_ok:
        regen = max(0.0, min(inp.regen_allowance_nm, inp.mcu_avail_regen_nm))
    return -regen, max(0.0, inp.mcu_avail_drive_nm)


def supervise(
    state: SupervisorState, inp: BcuInputs, abs_was_active: bool, p: BcuParams
) -> tuple[SupervisorState, Supervision]:
    """One cycle; ``abs_was_active``: any wheel in ABS last cycle (kept for the interface: the
    fallback may end in ABS since the E2E state machine judges the links)."""
    fault_mcu = (not inp.mcu_valid) or bool(int(inp.mcu_fault_flags) & MCU_REQUEST_FAULT_BITS)
    fault_vcu = not (inp.vcu_demand_valid and inp.regen_allowance_valid)
    faulty = fault_mcu or fault_vcu
    mcu_ok_s = 0.0 if faulty else state.mcu_ok_s + p.cycle_s
    links_seen = state.links_seen or not faulty
    fallback = state.fallback or faulty
    recovered = mcu_ok_s >= p.mcu_recovery_s or not state.links_seen
    if fallback and not faulty and recovered:
        fallback = False
    entries = state.entries + int(fallback and not state.fallback and state.links_seen)
    strategy = p.strategy
    if fallback and strategy != NoAbs.name:
        strategy = FALLBACK_STRATEGY
    regen_ok = not fallback and inp.regen_enable and inp.regen_allowance_valid and inp.mcu_valid
    shaft_lo, shaft_hi = shaft_limits(inp, regen_ok)
    if fallback:
        shaft_lo, shaft_hi = 0.0, 0.0
    verdict = Supervision(fault_mcu, fault_vcu, fallback, strategy, shaft_lo, shaft_hi)
    return SupervisorState(fallback, mcu_ok_s, links_seen, entries), verdict
