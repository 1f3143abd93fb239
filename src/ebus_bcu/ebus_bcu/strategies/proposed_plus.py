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

from typing import TYPE_CHECKING, Any

from ebus_bcu import rows
from ebus_bcu.strategies.base import command_on_rows
from ebus_bcu.strategies.proposed import motor_share_row, phase_plane_strategy_row

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Command, ControlMemory, Estimate, Supervision


class ProposedPlus:
    name = "proposed_plus"

    def command(
        self,
        est: Estimate,
        sup: Supervision,
        inputs: BcuInputs,
        memory: ControlMemory,
        p: BcuParams,
    ) -> tuple[ControlMemory, Command]:
        return command_on_rows(proposed_plus_row, est, sup, inputs, memory, p)


def proposed_plus_row(y: Any, at: int, est: Any, sup: Any, u: Any, p: BcuParams, cmd: Any) -> None:
    """One cycle of proposed_plus on the rows (strategies/base.py): proposed's row code with
    the allocation (a) and the learnt bias (b) of the module docstring."""
    phase_plane_strategy_row(y, at, est, sup, u, p, cmd, True)


def motor_share_nm(
    rear_abs: Sequence[int], est: Estimate, sup: Supervision, memory: ControlMemory, p: BcuParams
) -> float:
    """Per rear wheel motor torque (braking positive) of allocation (a), module docstring
    (`ebus_bcu.strategies.proposed.motor_share_row` on the records)."""
    y = rows.to_row(memory)
    return motor_share_row(tuple(rear_abs), y, 0, rows.to_row(est), rows.to_row(sup), p)
