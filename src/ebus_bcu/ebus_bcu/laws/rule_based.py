"""The conventional rule-based pneumatic ABS of one wheel (friction_only; front of regen_only).

Wheel deceleration and slip thresholds drive a small phase machine: hold on -a, release on deep
slip, hold while the wheel re-accelerates, then a stepped reapply (inflate pulses and holds)
until the wheel shows -a again or the chamber reaches the supply for ``rb_exit_s``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu.laws.common import PRESSURE_REACHED_PA, decel_entry_slip
from ebus_bcu.rows import (
    CM_ABS_ACTIVE,
    CM_RB_PHASE,
    CM_RB_TIMER,
    CMD_VALVE_OVERRIDE,
    E_ABS_ALLOWED,
    E_AX,
    E_AXLE_DEAD,
    E_SLIP,
    E_SUPPLY,
    E_V_REF,
    E_WHEEL_ACCEL,
    NONE,
    U_CHAMBER,
)
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams

RB_NORMAL, RB_HOLD, RB_RELEASE, RB_HOLD_ACCEL, RB_REAPPLY = 0, 1, 2, 3, 4
#: the valve commands as `rule_based_abs` returns them (floats, as in a `Command` row; NONE: no
#: ABS, follow the normal pressure target)
EXHAUST, HOLD, INFLATE = float(VALVE_EXHAUST), float(VALVE_HOLD), float(VALVE_INFLATE)


def rule_based_abs(
    phase: int,
    timer_s: float,
    slip: float,
    wheel_accel_mps2: float,
    accel_x_mps2: float,
    pressure_pa: float,
    supply_pa: float,
    enabled: bool,
    p: BcuParams,
    decel_slip: float,
) -> tuple[int, float, float]:
    """One cycle of the conventional pneumatic ABS of one wheel.

    Returns (phase, timer, valve command as a float, or `NONE` (NaN) = no ABS: follow the
    normal pressure target).
    The -a threshold is relative to the body: the wheel decelerates by more than
    ``rb_decel_margin_mps2`` beyond the vehicle, with a slip above ``decel_slip`` (the caller's
    `ebus_bcu.laws.common.decel_entry_slip`).
    """
    dt = p.cycle_s
    if not enabled:
        return RB_NORMAL, 0.0, NONE
    minus_a = wheel_accel_mps2 < accel_x_mps2 - p.rb_decel_margin_mps2
    deep = slip > p.rb_release_slip
    timer_s += dt
    if phase == RB_NORMAL:
        if deep:
            return RB_RELEASE, 0.0, EXHAUST
        if minus_a and slip > decel_slip:
            return RB_HOLD, 0.0, HOLD
        return RB_NORMAL, 0.0, NONE
    if phase == RB_HOLD:
        if deep:
            return RB_RELEASE, 0.0, EXHAUST
        if wheel_accel_mps2 >= accel_x_mps2:
            return RB_REAPPLY, 0.0, HOLD
        return RB_HOLD, timer_s, HOLD
    if phase == RB_RELEASE:
        if wheel_accel_mps2 > 0.0 or slip < p.abs_entry_min_slip:
            return RB_HOLD_ACCEL, 0.0, HOLD
        return RB_RELEASE, timer_s, EXHAUST
    if phase == RB_HOLD_ACCEL:
        if deep and wheel_accel_mps2 < 0.0:
            return RB_RELEASE, 0.0, EXHAUST
        if wheel_accel_mps2 < p.rb_reaccel_mps2 and not deep:
            return RB_REAPPLY, 0.0, INFLATE
        return RB_HOLD_ACCEL, timer_s, HOLD
    # RB_REAPPLY: stepped pressure rise until the wheel shows -a again
    if deep:
        return RB_RELEASE, 0.0, EXHAUST
    if minus_a:
        return RB_HOLD, 0.0, HOLD
    if pressure_pa >= supply_pa - PRESSURE_REACHED_PA and timer_s >= p.rb_exit_s:
        return RB_NORMAL, 0.0, NONE
    period = p.rb_pulse_inflate_s + p.rb_pulse_hold_s
    in_pulse = (timer_s - dt) % period < p.rb_pulse_inflate_s - 1e-9
    return RB_REAPPLY, timer_s, INFLATE if in_pulse else HOLD


def rule_based_wheel(i: int, y: Any, at: int, est: Any, u: Any, cmd: Any, p: BcuParams) -> None:
    """`rule_based_abs` on wheel i: its phase, timer and ABS flag in the `ControlMemory` row at
    offset ``at`` of ``y`` (updated in place), its valve command (`NONE` = no ABS) in the
    `Command` row ``cmd``; ``est`` the `Estimate` row, ``u`` the `BcuInputs` row."""
    phase, timer, valve = rule_based_abs(
        int(y[at + CM_RB_PHASE + i]),
        y[at + CM_RB_TIMER + i],
        est[E_SLIP + i],
        est[E_WHEEL_ACCEL + i],
        est[E_AX],
        u[U_CHAMBER + i],
        est[E_SUPPLY],
        est[E_ABS_ALLOWED] != 0.0 and est[E_AXLE_DEAD + i] == 0.0,
        p,
        decel_entry_slip(est[E_V_REF], p),
    )
    y[at + CM_RB_PHASE + i] = float(phase)
    y[at + CM_RB_TIMER + i] = timer
    y[at + CM_ABS_ACTIVE + i] = 1.0 if phase != RB_NORMAL else 0.0
    cmd[CMD_VALVE_OVERRIDE + i] = valve
