"""``proposed`` (the paper): phase-plane T_opt = T_steady + T_dyna on every wheel.

Rear: the motor delivers the common part of the two rear T_dyna within the MCU's envelope and
the VCU's regen allowance (the shaft limits of the supervision); the pneumatic brake tracks
T_steady plus the rear wheels' difference from the common part plus whatever the motor could
not deliver. Outside rear ABS the motor does series regen blending. Front: pneumatic only,
target T_opt. Left/right on each axle (axle.py): yaw-moment build-up on the front, modified
individual regulation on the rear (the targets T_opt; the motor's common part is within both).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from ebus_bcu.laws.axle import gma_allowance_nm, limit_pair, rear_allowance_nm
from ebus_bcu.laws.common import clip, rear_wheel_torque_nm, shaft_torque_nm
from ebus_bcu.laws.phase_plane_abs import phase_plane_target_nm, phase_plane_wheels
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
from ebus_bcu.strategies.base import mean_t_dyna_nm, series_blend_ramp_nm

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Estimate, Supervision


def front_targets_nm(
    est: Estimate, memory: ControlMemory, p: BcuParams
) -> tuple[float, float, float]:
    """(fl, fr) pneumatic targets and the new GMA time: T_opt of each front wheel, the higher
    within the yaw-moment build-up allowance of the lower (axle.py)."""
    allowance, gma_s = gma_allowance_nm(memory, memory.abs_active, est.excluded, p)
    fl, fr = limit_pair(*(phase_plane_target_nm(i, est, memory) for i in FRONT), allowance)
    return fl, fr, gma_s


class Proposed:
    name = "proposed"
    adapt_bias = False  # proposed_plus: learn T_steady's error from T_dyna

    def rear_motor_wheel_nm(
        self,
        rear_abs: list[int],
        est: Estimate,
        sup: Supervision,
        memory: ControlMemory,
        p: BcuParams,
    ) -> float:
        """The per rear wheel torque the motor delivers in rear ABS (braking positive): the
        paper's allocation, the common part of the rear wheels' T_dyna (negative: it drives)."""
        return mean_t_dyna_nm(rear_abs, est)

    def command(
        self,
        est: Estimate,
        sup: Supervision,
        inputs: BcuInputs,
        memory: ControlMemory,
        p: BcuParams,
    ) -> tuple[ControlMemory, Command]:
        adapt = self.adapt_bias and p.bias_adapt_tau_s > 0.0
        memory = phase_plane_wheels(range(N_WHEELS), est, memory, adapt, p)
        fl, fr, gma_s = front_targets_nm(est, memory, p)
        if any(memory.abs_active[i] for i in REAR):
            # the motor acts on the axle: its common part is the mean of both rear wheels',
            # in ABS or not (the axle is regulated as one, axle.py). With the wheels in ABS
            # alone, on split adhesion the ice wheel's T_dyna drove both wheels at +-2 kN m,
            # the ice wheel's speed jumped, its sensor was judged implausible and it locked.
            common = self.rear_motor_wheel_nm(list(REAR), est, sup, memory, p)
            motor = clip(shaft_torque_nm(common, p), sup.shaft_min_nm, sup.shaft_max_nm)
            mode = REQUEST_ABS
        else:
            motor = series_blend_ramp_nm(memory.motor_request_nm, est, sup, inputs, p)
            motor = clip(motor, sup.shaft_min_nm, 0.0)
            mode = REQUEST_REGEN_BLEND if motor < 0.0 else REQUEST_NONE
        delivered = rear_wheel_torque_nm(motor, p)
        t_rl, t_rr = limit_pair(
            *(phase_plane_target_nm(i, est, memory) for i in REAR),
            rear_allowance_nm(memory.abs_active, est.excluded, p),
        )
        rl, rr = t_rl - delivered, t_rr - delivered
        command = Command((fl, fr, rl, rr), (None,) * N_WHEELS, motor, mode)
        return replace(memory, gma_s=gma_s), command
