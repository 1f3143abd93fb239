"""``friction_only`` (commercial practice, and the fail-safe of every other strategy).

Rule-based pneumatic ABS on all wheels (rule_based.py), with the left/right regulation of
every ABS strategy (axle.py: yaw-moment build-up on the front, modified individual regulation
on the rear, acting on the measured chamber pressures). Series regen blending outside ABS,
ramped out when a rear wheel's slip passes ``regen_pre_abs_slip``; zero regen request the moment
any wheel is in ABS, and no regen again until the pedal is released.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu.laws.axle import cap_rule_based_row, gma_allowance_row, rear_allowance_row
from ebus_bcu.laws.common import clip, ramp, rear_wheel_torque_nm
from ebus_bcu.laws.rule_based import rule_based_wheel
from ebus_bcu.records import FRONT, N_WHEELS, REAR, REQUEST_NONE, REQUEST_REGEN_BLEND
from ebus_bcu.rows import (
    CM_ABS_ACTIVE,
    CM_GMA,
    CM_MOTOR_REQUEST,
    CM_REGEN_INHIBIT,
    CMD_MOTOR_REQUEST,
    CMD_REQUEST_MODE,
    CMD_TORQUE_TARGET,
    CMD_VALVE_OVERRIDE,
    E_BRAKING,
    E_DEMAND,
    E_SLIP,
    NONE,
    SUP_SHAFT_MIN,
)
from ebus_bcu.strategies.base import command_on_rows, series_blend_ramp_nm

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Command, ControlMemory, Estimate, Supervision


class FrictionOnly:
    name = "friction_only"

    def command(
        self,
        est: Estimate,
        sup: Supervision,
        inputs: BcuInputs,
        memory: ControlMemory,
        p: BcuParams,
    ) -> tuple[ControlMemory, Command]:
        return command_on_rows(friction_only_row, est, sup, inputs, memory, p)


def friction_only_row(y: Any, at: int, est: Any, sup: Any, u: Any, p: BcuParams, cmd: Any) -> None:
    """One cycle of friction_only (module docstring) on the rows (strategies/base.py)."""
    for i in range(N_WHEELS):
        rule_based_wheel(i, y, at, est, u, cmd, p)
    any_abs = False
    for i in range(N_WHEELS):
        any_abs = any_abs or y[at + CM_ABS_ACTIVE + i] != 0.0
    regen_inhibit = y[at + CM_REGEN_INHIBIT] != 0.0 or any_abs
    pre_abs = False
    for i in REAR:
        pre_abs = pre_abs or est[E_SLIP + i] > p.regen_pre_abs_slip
    motor = y[at + CM_MOTOR_REQUEST]
    if regen_inhibit or est[E_BRAKING] == 0.0:
        motor = 0.0
    elif pre_abs:
        motor = ramp(motor, 0.0, p.regen_ramp_nm_per_s, p.cycle_s)
    else:
        motor = series_blend_ramp_nm(motor, est, sup, u, p)
    motor = clip(motor, sup[SUP_SHAFT_MIN], 0.0)
    share = rear_wheel_torque_nm(motor, p)
    for i in range(N_WHEELS):
        target = NONE
        if cmd[CMD_VALVE_OVERRIDE + i] != cmd[CMD_VALVE_OVERRIDE + i]:  # no valve command
            target = est[E_DEMAND + i] - (share if i in REAR else 0.0)
        cmd[CMD_TORQUE_TARGET + i] = target
    gma, gma_s = gma_allowance_row(y, at, est, p)
    tol = p.axle_brake_tolerance_ratio
    cap_rule_based_row(FRONT[0], FRONT[1], gma, y, at, est, cmd, tol)
    rear = rear_allowance_row(y, at, est, p)
    cap_rule_based_row(REAR[0], REAR[1], rear, y, at, est, cmd, tol)
    cmd[CMD_MOTOR_REQUEST] = motor
    cmd[CMD_REQUEST_MODE] = float(REQUEST_REGEN_BLEND if motor < 0.0 else REQUEST_NONE)
    y[at + CM_REGEN_INHIBIT] = 1.0 if regen_inhibit else 0.0
    y[at + CM_GMA] = gma_s
