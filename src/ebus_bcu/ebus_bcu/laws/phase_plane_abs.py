"""ABS entry, exit and the steady-torque filter of the phase-plane strategies, per wheel.

A wheel enters ABS on a slip above ``abs_entry_slip`` or a deceleration beyond the body's by
``abs_entry_decel_margin_mps2`` (with at least ``abs_entry_min_slip`` and
``abs_entry_min_deficit_mps`` of speed: `decel_entry_slip`), and leaves it once the
driver's demand has stayed below its ABS torque for ``abs_exit_s``. In ABS its pneumatic target
is the low-passed T_steady (``steady_torque_tau_s``) plus an optional learnt bias (held while
the target is outside the brakes' range, `bias_saturated`) plus T_dyna (phase_plane.py);
outside ABS the driver's demand.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu import rows
from ebus_bcu.laws.common import decel_entry_slip, lowpass
from ebus_bcu.records import ControlMemory
from ebus_bcu.rows import (
    CM_ABS_ACTIVE,
    CM_ABS_EXIT,
    CM_DYNA_BIAS,
    CM_T_STEADY_FILT,
    E_ABS_ALLOWED,
    E_AX,
    E_AXLE_DEAD,
    E_DEMAND,
    E_SLIP,
    E_T_DYNA,
    E_T_STEADY,
    E_V_REF,
    E_WHEEL_ACCEL,
)

if TYPE_CHECKING:
    from collections.abc import Iterable

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import Estimate


def phase_plane_wheels(
    wheels: Iterable[int], est: Estimate, memory: ControlMemory, adapt_bias: bool, p: BcuParams
) -> ControlMemory:
    """`phase_plane_wheel` on each of ``wheels``, on the records: the new memory."""
    y, e = rows.to_row(memory), rows.to_row(est)
    for i in wheels:
        phase_plane_wheel(i, y, 0, e, adapt_bias, p)
    return rows.from_row(ControlMemory, y)


def phase_plane_wheel(i: int, y: Any, at: int, est: Any, adapt_bias: bool, p: BcuParams) -> None:
    """Entry/exit and steady filter of wheel i, on the `ControlMemory` row at offset ``at`` of
    ``y`` (read and updated in place) and the `Estimate` row ``est``; ``adapt_bias`` moves the
    low-passed T_dyna into the steady target (time constant ``bias_adapt_tau_s``,
    proposed_plus)."""
    dt = p.cycle_s
    active = y[at + CM_ABS_ACTIVE + i] != 0.0
    exit_s = y[at + CM_ABS_EXIT + i]
    tsf = y[at + CM_T_STEADY_FILT + i]
    bias = y[at + CM_DYNA_BIAS + i]
    slip = est[E_SLIP + i]
    t_st, t_dy, demand = est[E_T_STEADY + i], est[E_T_DYNA + i], est[E_DEMAND + i]
    decel_slip = decel_entry_slip(est[E_V_REF], p)
    entry = slip > p.abs_entry_slip or (
        est[E_WHEEL_ACCEL + i] < est[E_AX] - p.abs_entry_decel_margin_mps2 and slip > decel_slip
    )
    if est[E_ABS_ALLOWED] == 0.0 or est[E_AXLE_DEAD + i] != 0.0:
        active, exit_s = False, 0.0
    elif not active and entry:
        active, exit_s = True, 0.0
        tsf = min(t_st, demand)
        bias = 0.0
    elif active:
        below = demand < tsf + bias
        exit_s = exit_s + dt if below else 0.0
        if exit_s >= p.abs_exit_s:
            active, exit_s = False, 0.0
    if active:
        tsf = lowpass(tsf, t_st, p.steady_torque_tau_s, dt)
        if adapt_bias and not bias_saturated(tsf + bias + t_dy, t_dy, demand):
            bias = lowpass(bias, bias + t_dy, p.bias_adapt_tau_s, dt)
    else:
        tsf, bias = t_st, 0.0
    y[at + CM_ABS_ACTIVE + i] = 1.0 if active else 0.0
    y[at + CM_ABS_EXIT + i] = exit_s
    y[at + CM_T_STEADY_FILT + i] = tsf
    y[at + CM_DYNA_BIAS + i] = bias


def bias_saturated(target_nm: float, t_dyna_nm: float, demand_nm: float) -> bool:
    """Anti-windup of the learnt bias (conditional integration): it integrates T_dyna, so it
    must not while the wheel's target is already outside what the brakes can give (below 0 or
    above the driver's demand) and T_dyna pushes further out. Without this, 1.5 s of deep slip
    wound the bias to -28 kN m: for seconds after the wheel recovered its target stayed below
    zero (valves exhausted, no regen share)."""
    return (target_nm <= 0.0 and t_dyna_nm < 0.0) or (target_nm >= demand_nm and t_dyna_nm > 0.0)


def phase_plane_target_nm(i: int, y: Any, at: int, est: Any) -> float:
    """Pneumatic torque wanted on wheel i: T_steady filtered + bias + T_dyna in ABS, else the
    driver's demand (the `ControlMemory` row at offset ``at`` of ``y``, the `Estimate` row
    ``est``)."""
    if y[at + CM_ABS_ACTIVE + i] != 0.0:
        return y[at + CM_T_STEADY_FILT + i] + y[at + CM_DYNA_BIAS + i] + est[E_T_DYNA + i]
    return est[E_DEMAND + i]
