"""``friction_only`` (commercial practice, and the fail-safe of every other strategy).

Rule-based pneumatic ABS on all wheels (rule_based.py), with the left/right regulation of
every ABS strategy (axle.py: yaw-moment build-up on the front, modified individual regulation
on the rear, acting on the measured chamber pressures). Series regen blending outside ABS,
ramped out when a rear wheel's slip passes ``regen_pre_abs_slip``; zero regen request the moment
any wheel is in ABS, and no regen again until the pedal is released.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from ebus_bcu.laws.axle import cap_rule_based, gma_allowance_nm, rear_allowance_nm
from ebus_bcu.laws.common import clip, ramp, rear_wheel_torque_nm
from ebus_bcu.laws.rule_based import rule_based_wheels
from ebus_bcu.records import (
    FRONT,
    N_WHEELS,
    REAR,
    REQUEST_NONE,
    REQUEST_REGEN_BLEND,
    Command,
    ControlMemory,
)
from ebus_bcu.strategies.base import series_blend_ramp_nm

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Estimate, Supervision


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
        direct: list[int | None] = [None] * N_WHEELS
        memory = rule_based_wheels(range(N_WHEELS), est, inputs, memory, direct, p)
        regen_inhibit = memory.regen_inhibit or any(memory.abs_active)
        pre_abs = any(est.slip[i] > p.regen_pre_abs_slip for i in REAR)
        motor = memory.motor_request_nm
        if regen_inhibit or not est.braking:
            motor = 0.0
        elif pre_abs:
            motor = ramp(motor, 0.0, p.regen_ramp_nm_per_s, p.cycle_s)
        else:
            motor = series_blend_ramp_nm(motor, est, sup, inputs, p)
        motor = clip(motor, sup.shaft_min_nm, 0.0)
        share = rear_wheel_torque_nm(motor, p)
        target: list[float | None] = [
            est.demand_nm[i] - (share if i in REAR else 0.0) if direct[i] is None else None
            for i in range(N_WHEELS)
        ]
        gma, gma_s = gma_allowance_nm(memory, memory.abs_active, est.excluded, p)
        active = memory.abs_active
        tol = p.axle_brake_tolerance_ratio
        cap_rule_based(FRONT, gma, est.pneumatic_nm, est.demand_nm, active, target, direct, tol)
        rear = rear_allowance_nm(memory.abs_active, est.excluded, p)
        cap_rule_based(REAR, rear, est.pneumatic_nm, est.demand_nm, active, target, direct, tol)
        mode = REQUEST_REGEN_BLEND if motor < 0.0 else REQUEST_NONE
        memory = replace(memory, regen_inhibit=regen_inhibit, gma_s=gma_s)
        return memory, Command(tuple(target), tuple(direct), motor, mode)
