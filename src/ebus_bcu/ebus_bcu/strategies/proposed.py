"""``proposed`` (the paper): phase-plane T_opt = T_steady + T_dyna on every wheel.

Rear: the motor delivers the common part of the two rear T_dyna within the MCU's envelope and
the VCU's regen allowance (the shaft limits of the supervision); the pneumatic brake tracks
T_steady plus the rear wheels' difference from the common part plus whatever the motor could
not deliver. Outside rear ABS the motor does series regen blending. Front: pneumatic only,
target T_opt, with a yaw-moment build-up delay (GMA) between the two front wheels.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from ebus_bcu.strategies.base import (
    FRONT,
    N_WHEELS,
    REAR,
    REQUEST_ABS,
    REQUEST_NONE,
    REQUEST_REGEN_BLEND,
    Command,
    ControlMemory,
    clip,
    rear_wheel_torque_nm,
    series_blend_ramp_nm,
    shaft_torque_nm,
)
from ebus_bcu.strategies.phase_plane_abs import phase_plane_target_nm, phase_plane_wheels

if TYPE_CHECKING:
    from ebus_bcu.bcu import BcuInputs
    from ebus_bcu.params import BcuParams
    from ebus_bcu.stages.estimate import Estimate
    from ebus_bcu.stages.supervise import Supervision


def front_targets_nm(
    est: Estimate, memory: ControlMemory, p: BcuParams
) -> tuple[float, float, float]:
    """(fl, fr) pneumatic targets and the new GMA time.

    Yaw-moment build-up delay (GMA) on the steered axle: once a front wheel is in ABS, the other
    front wheel's torque may exceed it by a difference that grows at ``gma_rate_nm_per_s``, so a
    split-mu yaw moment builds slowly enough for the driver.
    """
    target = [phase_plane_target_nm(i, est, memory) for i in FRONT]
    gma_s = memory.gma_s
    if p.gma_rate_nm_per_s > 0.0 and (memory.abs_active[0] or memory.abs_active[1]):
        gma_s += p.cycle_s
        low = min(target[0], target[1])
        target = [min(t, low + p.gma_rate_nm_per_s * gma_s) for t in target]
    else:
        gma_s = 0.0
    return target[0], target[1], gma_s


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
        return sum(est.t_dyna_nm[i] for i in rear_abs) / len(rear_abs)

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
        rear_abs = [i for i in REAR if memory.abs_active[i]]
        if rear_abs:
            common = self.rear_motor_wheel_nm(rear_abs, est, sup, memory, p)
            motor = clip(shaft_torque_nm(common, p), sup.shaft_min_nm, sup.shaft_max_nm)
            mode = REQUEST_ABS
        else:
            motor = series_blend_ramp_nm(memory.motor_request_nm, est, sup, inputs, p)
            motor = clip(motor, sup.shaft_min_nm, 0.0)
            mode = REQUEST_REGEN_BLEND if motor < 0.0 else REQUEST_NONE
        delivered = rear_wheel_torque_nm(motor, p)
        rl, rr = (phase_plane_target_nm(i, est, memory) - delivered for i in REAR)
        command = Command((fl, fr, rl, rr), (None,) * N_WHEELS, motor, mode)
        return replace(memory, gma_s=gma_s), command
