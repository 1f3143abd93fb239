"""The conventional rule-based pneumatic ABS of one wheel (friction_only; front of regen_only).

Wheel deceleration and slip thresholds drive a small phase machine: hold on -a, release on deep
slip, hold while the wheel re-accelerates, then a stepped reapply (inflate pulses and holds)
until the wheel shows -a again or the chamber reaches the supply for ``rb_exit_s``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from ebus_bcu.laws.common import PRESSURE_REACHED_PA, decel_entry_slip
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

if TYPE_CHECKING:
    from collections.abc import Iterable

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, ControlMemory, Estimate

RB_NORMAL, RB_HOLD, RB_RELEASE, RB_HOLD_ACCEL, RB_REAPPLY = 0, 1, 2, 3, 4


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
) -> tuple[int, float, int | None]:
    """One cycle of the conventional pneumatic ABS of one wheel.

    Returns (phase, timer, valve command or None = no ABS: follow the normal pressure target).
    The -a threshold is relative to the body: the wheel decelerates by more than
    ``rb_decel_margin_mps2`` beyond the vehicle, with a slip above ``decel_slip`` (the caller's
    `ebus_bcu.laws.common.decel_entry_slip`).
    """
    dt = p.cycle_s
    if not enabled:
        return RB_NORMAL, 0.0, None
    minus_a = wheel_accel_mps2 < accel_x_mps2 - p.rb_decel_margin_mps2
    deep = slip > p.rb_release_slip
    timer_s += dt
    if phase == RB_NORMAL:
        if deep:
            return RB_RELEASE, 0.0, VALVE_EXHAUST
        if minus_a and slip > decel_slip:
            return RB_HOLD, 0.0, VALVE_HOLD
        return RB_NORMAL, 0.0, None
    if phase == RB_HOLD:
        if deep:
            return RB_RELEASE, 0.0, VALVE_EXHAUST
        if wheel_accel_mps2 >= accel_x_mps2:
            return RB_REAPPLY, 0.0, VALVE_HOLD
        return RB_HOLD, timer_s, VALVE_HOLD
    if phase == RB_RELEASE:
        if wheel_accel_mps2 > 0.0 or slip < p.abs_entry_min_slip:
            return RB_HOLD_ACCEL, 0.0, VALVE_HOLD
        return RB_RELEASE, timer_s, VALVE_EXHAUST
    if phase == RB_HOLD_ACCEL:
        if deep and wheel_accel_mps2 < 0.0:
            return RB_RELEASE, 0.0, VALVE_EXHAUST
        if wheel_accel_mps2 < p.rb_reaccel_mps2 and not deep:
            return RB_REAPPLY, 0.0, VALVE_INFLATE
        return RB_HOLD_ACCEL, timer_s, VALVE_HOLD
    # RB_REAPPLY: stepped pressure rise until the wheel shows -a again
    if deep:
        return RB_RELEASE, 0.0, VALVE_EXHAUST
    if minus_a:
        return RB_HOLD, 0.0, VALVE_HOLD
    if pressure_pa >= supply_pa - PRESSURE_REACHED_PA and timer_s >= p.rb_exit_s:
        return RB_NORMAL, 0.0, None
    period = p.rb_pulse_inflate_s + p.rb_pulse_hold_s
    in_pulse = (timer_s - dt) % period < p.rb_pulse_inflate_s - 1e-9
    return RB_REAPPLY, timer_s, VALVE_INFLATE if in_pulse else VALVE_HOLD


def rule_based_wheels(
    wheels: Iterable[int],
    est: Estimate,
    inputs: BcuInputs,
    memory: ControlMemory,
    valve_override: list[int | None],
    p: BcuParams,
) -> ControlMemory:
    """`rule_based_abs` on each of ``wheels``: their phase, timer and ABS flag in the returned
    memory, their valve commands (None = no ABS) written into ``valve_override``."""
    phase, timer, active = list(memory.rb_phase), list(memory.rb_timer_s), list(memory.abs_active)
    decel_slip = decel_entry_slip(est.v_ref_mps, p)
    for i in wheels:
        phase[i], timer[i], valve_override[i] = rule_based_abs(
            phase[i],
            timer[i],
            est.slip[i],
            est.wheel_accel_mps2[i],
            est.accel_x_mps2,
            inputs.chamber_pressure_pa[i],
            est.foot_valve_pressure_pa,
            est.abs_allowed and not est.axle_dead[i],
            p,
            decel_slip,
        )
        active[i] = phase[i] != RB_NORMAL
    return replace(memory, rb_phase=tuple(phase), rb_timer_s=tuple(timer), abs_active=tuple(active))
