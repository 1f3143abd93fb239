"""``regen_only``: rear ABS by the motor alone, the approach the paper cites as limited.

Rear: phase-plane entry/exit (laws/phase_plane_abs.py); in ABS a PID on the higher rear slip
(conditional integration against windup) around the regen share frozen at ABS entry; the rear
friction brake keeps the driver demand minus that share, unmodulated; a lock guard vents a rear
chamber only above ``rb_lock_slip`` (the legal safety net) until the slip is below half of it.
Outside rear ABS: series regen blending. The front has no motor: rule-based pneumatic ABS.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from ebus_bcu.laws.common import clip, rear_wheel_torque_nm, shaft_torque_nm
from ebus_bcu.laws.phase_plane_abs import phase_plane_wheels
from ebus_bcu.laws.rule_based import RB_NORMAL, RB_RELEASE, rule_based_wheels
from ebus_bcu.records import (
    FRONT,
    N_WHEELS,
    REAR,
    REQUEST_ABS,
    REQUEST_NONE,
    REQUEST_REGEN_BLEND,
    Command,
    ControlMemory,
)
from ebus_bcu.strategies.base import series_blend_ramp_nm
from ebus_msgs_py.constants import VALVE_EXHAUST

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Estimate, Supervision


def slip_pid(
    before: ControlMemory, est: Estimate, sup: Supervision, p: BcuParams
) -> tuple[float, float, float, float]:
    """(shaft request, regen share at entry, integral, error) of one cycle of rear ABS."""
    dt = p.cycle_s
    entry, integral, prev = (
        before.regen_only_entry_wheel_nm,
        before.pid_integral,
        before.pid_prev_error,
    )
    if not any(before.abs_active[i] for i in REAR):  # rear ABS starts: freeze the regen share
        entry = rear_wheel_torque_nm(min(before.motor_request_nm, 0.0), p)
        integral, prev = 0.0, 0.0
    err = max(est.slip[i] for i in REAR) - p.slip_target
    base = shaft_torque_nm(entry, p)
    u_pi = p.pid_kp_nm * err + p.pid_ki_nm_per_s * integral
    u = u_pi + p.pid_kd_nm_s * (err - prev) / dt
    raw = base + u
    # braking only: the motor may release to zero but never drive (a passive wheel-speed sensor
    # cannot tell a wheel driven backwards from one rolling forwards: a drive torque at a stop
    # pushed the bus backwards on ice)
    lo, hi = sup.shaft_min_nm, min(sup.shaft_max_nm, 0.0)
    motor = clip(raw, lo, hi)
    # conditional integration: no integration that pushes further into saturation
    if not ((raw > hi and err > 0) or (raw < lo and err < 0)):
        integral += err * dt
    return motor, entry, integral, err


class RegenOnly:
    name = "regen_only"

    def command(
        self,
        est: Estimate,
        sup: Supervision,
        inputs: BcuInputs,
        memory: ControlMemory,
        p: BcuParams,
    ) -> tuple[ControlMemory, Command]:
        before = memory
        direct: list[int | None] = [None] * N_WHEELS
        target: list[float | None] = [None] * N_WHEELS
        memory = phase_plane_wheels(REAR, est, memory, False, p)
        memory = rule_based_wheels(FRONT, est, inputs, memory, direct, p)
        for i in FRONT:
            if direct[i] is None:
                target[i] = est.demand_nm[i]
        rb_phase = list(memory.rb_phase)
        if any(memory.abs_active[i] for i in REAR):
            motor, entry, integral, prev = slip_pid(before, est, sup, p)
            mode = REQUEST_ABS
            for i in REAR:  # lock guard
                if est.slip[i] > p.rb_lock_slip:
                    rb_phase[i] = RB_RELEASE
                elif rb_phase[i] == RB_RELEASE and est.slip[i] < p.rb_lock_slip / 2.0:
                    rb_phase[i] = RB_NORMAL
                if rb_phase[i] == RB_RELEASE:
                    direct[i] = VALVE_EXHAUST
                else:
                    target[i] = est.demand_nm[i] - entry
        else:
            entry, integral, prev = 0.0, 0.0, 0.0
            motor = clip(
                series_blend_ramp_nm(memory.motor_request_nm, est, sup, inputs, p),
                sup.shaft_min_nm,
                0.0,
            )
            share = rear_wheel_torque_nm(motor, p)
            for i in REAR:
                rb_phase[i] = RB_NORMAL
                target[i] = est.demand_nm[i] - share
            mode = REQUEST_REGEN_BLEND if motor < 0.0 else REQUEST_NONE
        memory = replace(
            memory,
            rb_phase=tuple(rb_phase),
            pid_integral=integral,
            pid_prev_error=prev,
            regen_only_entry_wheel_nm=entry,
        )
        return memory, Command(tuple(target), tuple(direct), motor, mode)
