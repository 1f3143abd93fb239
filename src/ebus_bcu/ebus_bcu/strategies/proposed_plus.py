"""``proposed_plus`` (beyond the paper): ``proposed`` with an allocation that regenerates while it
modulates, and an adaptive de-bias of T_steady.

(a) **Steady share on the motor, releases on the motor, re-applies on the valves.** In rear
ABS the motor carries as much of the rear axle's steady torque as it can this cycle, and takes
the release part of the dynamic torque, within its range:

    capacity  C = -shaft_min_nm * i / 2          per rear wheel: this cycle's MCU envelope
                                                 (AvailRegenTorque) and the VCU allowance
    share     S = min(max(min(T_st,rl, T_st,rr), 0), C)
    release   R = min(mean(T_dyna of both rear wheels), 0)
    motor     M = clip(S + R, 0, C)
    valves    P_i = T_opt,i - M                  (each rear wheel)

The differential gives both rear wheels the same motor torque, so the share is bounded by the
lower rear steady torque; the left/right difference and what exceeds the motor's range stay with
the valves. A release goes to the motor (it drops its share within ms), a re-apply to the
valves, whose inflow builds torque gently: a motor that re-applied as fast as it released drove
the rear wheels into a limit cycle (docs/CONTROL.md). The motor never drives here (M >= 0). With
a rear wheel-speed sensor excluded there is no steady share, so that the actuation stage can
hold the unseen wheel below its partner with its valve.

(b) **Adaptive de-bias:** the low-passed T_dyna of each wheel (``bias_adapt_tau_s``) is moved
into its steady target, so an overestimated T_steady (mass, load share, lagging pneumatic) no
longer leaves T_dyna negative on average; held while the target is outside the brakes' range
(laws/phase_plane_abs.bias_saturated).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ebus_bcu.laws.common import clip, rear_wheel_torque_nm
from ebus_bcu.records import REAR
from ebus_bcu.strategies.base import mean_t_dyna_nm
from ebus_bcu.strategies.proposed import Proposed

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import ControlMemory, Estimate, Supervision


def rear_steady_nm(i: int, est: Estimate, memory: ControlMemory) -> float:
    """The steady part of rear wheel i's target: T_steady filtered + learnt bias in ABS, else
    the driver's demand (the wheel is not modulated)."""
    if memory.abs_active[i]:
        return memory.t_steady_filt_nm[i] + memory.dyna_bias_nm[i]
    return est.demand_nm[i]


def motor_share_nm(
    rear_abs: list[int], est: Estimate, sup: Supervision, memory: ControlMemory, p: BcuParams
) -> float:
    """Per rear wheel motor torque (braking positive) of allocation (a), module docstring."""
    capacity = max(rear_wheel_torque_nm(sup.shaft_min_nm, p), 0.0)
    if est.excluded[REAR[0]] or est.excluded[REAR[1]]:
        # a rear wheel without its sensor: no steady share, only the common dynamic part
        # (never driving), so that the actuation stage can hold the unseen wheel below its
        # partner with the valves (with the share, the unseen rear wheel locked on snow)
        return clip(mean_t_dyna_nm(rear_abs, est), 0.0, capacity)
    steady = min(rear_steady_nm(i, est, memory) for i in REAR)
    share = clip(steady, 0.0, capacity)
    release = min(mean_t_dyna_nm(rear_abs, est), 0.0)
    return clip(share + release, 0.0, capacity)


class ProposedPlus(Proposed):
    name = "proposed_plus"
    adapt_bias = True

    def rear_motor_wheel_nm(
        self,
        rear_abs: list[int],
        est: Estimate,
        sup: Supervision,
        memory: ControlMemory,
        p: BcuParams,
    ) -> float:
        return motor_share_nm(rear_abs, est, sup, memory, p)
