"""``regen_only``: rear ABS by the motor alone, the approach the paper cites as limited.

Rear: phase-plane entry/exit (laws/phase_plane_abs.py); in ABS a PID on the higher rear slip
(conditional integration against windup) around the regen share frozen at ABS entry; the rear
friction brake keeps the driver demand minus that share, unmodulated; a lock guard vents a rear
chamber only above ``rb_lock_slip`` (the legal safety net) until the slip is below half of it.
Outside rear ABS: series regen blending. The front has no motor: rule-based pneumatic ABS.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu.laws.common import clip, rear_wheel_torque_nm, shaft_torque_nm
from ebus_bcu.laws.phase_plane_abs import phase_plane_wheel
from ebus_bcu.laws.rule_based import RB_NORMAL, RB_RELEASE, rule_based_wheel
from ebus_bcu.records import (
    FRONT,
    REAR,
    REQUEST_ABS,
    REQUEST_NONE,
    REQUEST_REGEN_BLEND,
)
from ebus_bcu.rows import (
    CM_ABS_ACTIVE,
    CM_MOTOR_REQUEST,
    CM_PID_INTEGRAL,
    CM_PID_PREV_ERROR,
    CM_RB_PHASE,
    CM_REGEN_ONLY_ENTRY,
    CMD_MOTOR_REQUEST,
    CMD_REQUEST_MODE,
    CMD_TORQUE_TARGET,
    CMD_VALVE_OVERRIDE,
    E_DEMAND,
    E_SLIP,
    NONE,
    SUP_SHAFT_MAX,
    SUP_SHAFT_MIN,
)
from ebus_bcu.strategies.base import command_on_rows, series_blend_ramp_nm
from ebus_msgs_py.constants import VALVE_EXHAUST

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Command, ControlMemory, Estimate, Supervision


def slip_pid(
    y: Any, at: int, rear_abs_before: bool, est: Any, sup: Any, p: BcuParams
) -> tuple[float, float, float, float]:
    """(shaft request, regen share at entry, integral, error) of one cycle of rear ABS: the PID's
    memory (its integral, last error, the share at entry, last cycle's shaft request) read from
    the `ControlMemory` row at offset ``at`` of ``y`` (none of it changed yet this cycle);
    ``rear_abs_before``: a rear wheel was in ABS last cycle; the `Estimate` and `Supervision`
    rows."""
    dt = p.cycle_s
    entry = y[at + CM_REGEN_ONLY_ENTRY]
    integral = y[at + CM_PID_INTEGRAL]
    prev = y[at + CM_PID_PREV_ERROR]
    if not rear_abs_before:  # rear ABS starts: freeze the regen share
        entry = rear_wheel_torque_nm(min(y[at + CM_MOTOR_REQUEST], 0.0), p)
        integral, prev = 0.0, 0.0
    err = max(est[E_SLIP + REAR[0]], est[E_SLIP + REAR[1]]) - p.slip_target
    base = shaft_torque_nm(entry, p)
    u_pi = p.pid_kp_nm * err + p.pid_ki_nm_per_s * integral
    u = u_pi + p.pid_kd_nm_s * (err - prev) / dt
    raw = base + u
    # braking only: the motor may release to zero but never drive (a passive wheel-speed sensor
    # cannot tell a wheel driven backwards from one rolling forwards: a drive torque at a stop
    # pushed the bus backwards on ice)
    lo, hi = sup[SUP_SHAFT_MIN], min(sup[SUP_SHAFT_MAX], 0.0)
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
        return command_on_rows(regen_only_row, est, sup, inputs, memory, p)


def regen_only_row(y: Any, at: int, est: Any, sup: Any, u: Any, p: BcuParams, cmd: Any) -> None:
    """One cycle of regen_only (module docstring) on the rows (strategies/base.py)."""
    rear_abs_before = (
        y[at + CM_ABS_ACTIVE + REAR[0]] != 0.0 or y[at + CM_ABS_ACTIVE + REAR[1]] != 0.0
    )
    for i in REAR:
        phase_plane_wheel(i, y, at, est, False, p)
    for i in FRONT:
        rule_based_wheel(i, y, at, est, u, cmd, p)
        no_valve = cmd[CMD_VALVE_OVERRIDE + i] != cmd[CMD_VALVE_OVERRIDE + i]
        cmd[CMD_TORQUE_TARGET + i] = est[E_DEMAND + i] if no_valve else NONE
    if y[at + CM_ABS_ACTIVE + REAR[0]] != 0.0 or y[at + CM_ABS_ACTIVE + REAR[1]] != 0.0:
        motor, entry, integral, prev = slip_pid(y, at, rear_abs_before, est, sup, p)
        mode = REQUEST_ABS
        for i in REAR:  # lock guard
            slip = est[E_SLIP + i]
            phase = y[at + CM_RB_PHASE + i]
            if slip > p.rb_lock_slip:
                phase = float(RB_RELEASE)
            elif phase == RB_RELEASE and slip < p.rb_lock_slip / 2.0:
                phase = float(RB_NORMAL)
            y[at + CM_RB_PHASE + i] = phase
            if phase == RB_RELEASE:
                cmd[CMD_VALVE_OVERRIDE + i] = float(VALVE_EXHAUST)
                cmd[CMD_TORQUE_TARGET + i] = NONE
            else:
                cmd[CMD_VALVE_OVERRIDE + i] = NONE
                cmd[CMD_TORQUE_TARGET + i] = est[E_DEMAND + i] - entry
    else:
        entry, integral, prev = 0.0, 0.0, 0.0
        motor = clip(
            series_blend_ramp_nm(y[at + CM_MOTOR_REQUEST], est, sup, u, p),
            sup[SUP_SHAFT_MIN],
            0.0,
        )
        share = rear_wheel_torque_nm(motor, p)
        for i in REAR:
            y[at + CM_RB_PHASE + i] = float(RB_NORMAL)
            cmd[CMD_VALVE_OVERRIDE + i] = NONE
            cmd[CMD_TORQUE_TARGET + i] = est[E_DEMAND + i] - share
        mode = REQUEST_REGEN_BLEND if motor < 0.0 else REQUEST_NONE
    cmd[CMD_MOTOR_REQUEST] = motor
    cmd[CMD_REQUEST_MODE] = float(mode)
    y[at + CM_PID_INTEGRAL] = integral
    y[at + CM_PID_PREV_ERROR] = prev
    y[at + CM_REGEN_ONLY_ENTRY] = entry
