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

from dataclasses import replace
from typing import TYPE_CHECKING

from ebus_bcu.laws.common import decel_entry_slip, lowpass

if TYPE_CHECKING:
    from collections.abc import Iterable

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import ControlMemory, Estimate


def phase_plane_wheels(
    wheels: Iterable[int], est: Estimate, memory: ControlMemory, adapt_bias: bool, p: BcuParams
) -> ControlMemory:
    """Entry/exit and steady filter of each of ``wheels``; ``adapt_bias`` moves the low-passed
    T_dyna into the steady target (time constant ``bias_adapt_tau_s``, proposed_plus)."""
    dt = p.cycle_s
    active, exit_s = list(memory.abs_active), list(memory.abs_exit_s)
    tsf, bias = list(memory.t_steady_filt_nm), list(memory.dyna_bias_nm)
    slip, acc, ax = est.slip, est.wheel_accel_mps2, est.accel_x_mps2
    t_st, t_dy, demand = est.t_steady_nm, est.t_dyna_nm, est.demand_nm
    decel_slip = decel_entry_slip(est.v_ref_mps, p)
    for i in wheels:
        entry = slip[i] > p.abs_entry_slip or (
            acc[i] < ax - p.abs_entry_decel_margin_mps2 and slip[i] > decel_slip
        )
        if not est.abs_allowed or est.axle_dead[i]:
            active[i], exit_s[i] = False, 0.0
        elif not active[i] and entry:
            active[i], exit_s[i] = True, 0.0
            tsf[i] = min(t_st[i], demand[i])
            bias[i] = 0.0
        elif active[i]:
            below = demand[i] < tsf[i] + bias[i]
            exit_s[i] = exit_s[i] + dt if below else 0.0
            if exit_s[i] >= p.abs_exit_s:
                active[i], exit_s[i] = False, 0.0
        if active[i]:
            tsf[i] = lowpass(tsf[i], t_st[i], p.steady_torque_tau_s, dt)
            if adapt_bias and not bias_saturated(tsf[i] + bias[i] + t_dy[i], t_dy[i], demand[i]):
                bias[i] = lowpass(bias[i], bias[i] + t_dy[i], p.bias_adapt_tau_s, dt)
        else:
            tsf[i], bias[i] = t_st[i], 0.0
    return replace(
        memory,
        abs_active=tuple(active),
        abs_exit_s=tuple(exit_s),
        t_steady_filt_nm=tuple(tsf),
        dyna_bias_nm=tuple(bias),
    )


def bias_saturated(target_nm: float, t_dyna_nm: float, demand_nm: float) -> bool:
    """Anti-windup of the learnt bias (conditional integration): it integrates T_dyna, so it
    must not while the wheel's target is already outside what the brakes can give (below 0 or
    above the driver's demand) and T_dyna pushes further out. Without this, 1.5 s of deep slip
    wound the bias to -28 kN m: for seconds after the wheel recovered its target stayed below
    zero (valves exhausted, no regen share)."""
    return (target_nm <= 0.0 and t_dyna_nm < 0.0) or (target_nm >= demand_nm and t_dyna_nm > 0.0)


def phase_plane_target_nm(i: int, est: Estimate, memory: ControlMemory) -> float:
    """Pneumatic torque wanted on wheel i: T_steady filtered + bias + T_dyna in ABS, else the
    driver's demand."""
    if memory.abs_active[i]:
        return memory.t_steady_filt_nm[i] + memory.dyna_bias_nm[i] + est.t_dyna_nm[i]
    return est.demand_nm[i]
