"""``proposed`` (the paper): phase-plane T_opt = T_steady + T_dyna on every wheel.

Rear: the motor delivers the common part of the two rear T_dyna within the MCU's envelope and
the VCU's regen allowance (the shaft limits of the supervision); the pneumatic brake tracks
T_steady plus the rear wheels' difference from the common part plus whatever the motor could
not deliver. Outside rear ABS the motor does series regen blending. Front: pneumatic only,
target T_opt. Left/right on each axle (axle.py): yaw-moment build-up on the front, modified
individual regulation on the rear (the targets T_opt; the motor's common part is within both).

``proposed_plus`` is this unit's row code with ``plus`` set (its allocation and learnt bias,
proposed_plus.py's docstring): `phase_plane_strategy_row` takes the flag, and the allocation's functions
(`rear_steady_nm`, `motor_share_row`) are here, where the row code calls them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu.laws.axle import gma_allowance_row, limit_pair, rear_allowance_row
from ebus_bcu.laws.common import clip, rear_wheel_torque_nm, shaft_torque_nm
from ebus_bcu.laws.phase_plane_abs import phase_plane_target_nm, phase_plane_wheel
from ebus_bcu.records import (
    FRONT,
    N_WHEELS,
    REAR,
    REQUEST_ABS,
    REQUEST_NONE,
    REQUEST_REGEN_BLEND,
)
from ebus_bcu.rows import (
    CM_ABS_ACTIVE,
    CM_DYNA_BIAS,
    CM_GMA,
    CM_MOTOR_REQUEST,
    CM_T_STEADY_FILT,
    CMD_MOTOR_REQUEST,
    CMD_REQUEST_MODE,
    CMD_TORQUE_TARGET,
    CMD_VALVE_OVERRIDE,
    E_DEMAND,
    E_EXCLUDED,
    NONE,
    SUP_SHAFT_MAX,
    SUP_SHAFT_MIN,
)
from ebus_bcu.strategies.base import command_on_rows, mean_t_dyna_nm, series_blend_ramp_nm

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Command, ControlMemory, Estimate, Supervision


class Proposed:
    name = "proposed"

    def command(
        self,
        est: Estimate,
        sup: Supervision,
        inputs: BcuInputs,
        memory: ControlMemory,
        p: BcuParams,
    ) -> tuple[ControlMemory, Command]:
        return command_on_rows(proposed_row, est, sup, inputs, memory, p)


def proposed_row(y: Any, at: int, est: Any, sup: Any, u: Any, p: BcuParams, cmd: Any) -> None:
    """One cycle of proposed on the rows (strategies/base.py)."""
    phase_plane_strategy_row(y, at, est, sup, u, p, cmd, False)


def front_targets_nm(y: Any, at: int, est: Any, p: BcuParams) -> tuple[float, float, float]:
    """(fl, fr) pneumatic targets and the new GMA time: T_opt of each front wheel, the higher
    within the yaw-moment build-up allowance of the lower (axle.py); the `ControlMemory` row at
    offset ``at`` of ``y`` (this cycle's flags and filters), the `Estimate` row ``est``."""
    allowance, gma_s = gma_allowance_row(y, at, est, p)
    fl, fr = limit_pair(
        phase_plane_target_nm(FRONT[0], y, at, est),
        phase_plane_target_nm(FRONT[1], y, at, est),
        allowance,
    )
    return fl, fr, gma_s


def rear_motor_wheel_nm(y: Any, at: int, est: Any, sup: Any, p: BcuParams, plus: bool) -> float:
    """The per rear wheel torque the motor delivers in rear ABS (braking positive): proposed's,
    the paper's allocation, the common part of the rear wheels' T_dyna (negative: it drives);
    with ``plus`` proposed_plus's (`motor_share_row`)."""
    if plus:
        return motor_share_row(REAR, y, at, est, sup, p)
    return mean_t_dyna_nm(REAR, est)


def phase_plane_strategy_row(
    y: Any, at: int, est: Any, sup: Any, u: Any, p: BcuParams, cmd: Any, plus: bool
) -> None:
    """One cycle of proposed (``plus``: proposed_plus) on the rows (strategies/base.py)."""
    adapt = plus and p.bias_adapt_tau_s > 0.0  # proposed_plus: learn T_steady's error from T_dyna
    for i in range(N_WHEELS):
        phase_plane_wheel(i, y, at, est, adapt, p)
    fl, fr, gma_s = front_targets_nm(y, at, est, p)
    if y[at + CM_ABS_ACTIVE + REAR[0]] != 0.0 or y[at + CM_ABS_ACTIVE + REAR[1]] != 0.0:
        # the motor acts on the axle: its common part is the mean of both rear wheels',
        # in ABS or not (the axle is regulated as one, axle.py). With the wheels in ABS
        # alone, on split adhesion the ice wheel's T_dyna drove both wheels at +-2 kN m,
        # the ice wheel's speed jumped, its sensor was judged implausible and it locked.
        common = rear_motor_wheel_nm(y, at, est, sup, p, plus)
        motor = clip(shaft_torque_nm(common, p), sup[SUP_SHAFT_MIN], sup[SUP_SHAFT_MAX])
        mode = REQUEST_ABS
    else:
        motor = series_blend_ramp_nm(y[at + CM_MOTOR_REQUEST], est, sup, u, p)
        motor = clip(motor, sup[SUP_SHAFT_MIN], 0.0)
        mode = REQUEST_REGEN_BLEND if motor < 0.0 else REQUEST_NONE
    delivered = rear_wheel_torque_nm(motor, p)
    t_rl, t_rr = limit_pair(
        phase_plane_target_nm(REAR[0], y, at, est),
        phase_plane_target_nm(REAR[1], y, at, est),
        rear_allowance_row(y, at, est, p),
    )
    cmd[CMD_TORQUE_TARGET + FRONT[0]] = fl
    cmd[CMD_TORQUE_TARGET + FRONT[1]] = fr
    cmd[CMD_TORQUE_TARGET + REAR[0]] = t_rl - delivered
    cmd[CMD_TORQUE_TARGET + REAR[1]] = t_rr - delivered
    for i in range(N_WHEELS):
        cmd[CMD_VALVE_OVERRIDE + i] = NONE
    cmd[CMD_MOTOR_REQUEST] = motor
    cmd[CMD_REQUEST_MODE] = float(mode)
    y[at + CM_GMA] = gma_s


# --- proposed_plus's allocation (a) (proposed_plus.py's docstring) ---------------------------
def rear_steady_nm(i: int, y: Any, at: int, est: Any) -> float:
    """The steady part of rear wheel i's target: T_steady filtered + learnt bias in ABS, else
    the driver's demand (the wheel is not modulated)."""
    if y[at + CM_ABS_ACTIVE + i] != 0.0:
        return y[at + CM_T_STEADY_FILT + i] + y[at + CM_DYNA_BIAS + i]
    return est[E_DEMAND + i]


def motor_share_row(
    rear_abs: Sequence[int], y: Any, at: int, est: Any, sup: Any, p: BcuParams
) -> float:
    """Per rear wheel motor torque (braking positive) of proposed_plus's allocation (a), its
    T_dyna common to the wheels ``rear_abs``; the `ControlMemory` row at offset ``at`` of ``y``,
    the `Estimate` and `Supervision` rows."""
    capacity = max(rear_wheel_torque_nm(sup[SUP_SHAFT_MIN], p), 0.0)
    if est[E_EXCLUDED + REAR[0]] != 0.0 or est[E_EXCLUDED + REAR[1]] != 0.0:
        # a rear wheel without its sensor: no steady share, only the common dynamic part
        # (never driving), so that the actuation stage can hold the unseen wheel below its
        # partner with the valves (with the share, the unseen rear wheel locked on snow)
        return clip(mean_t_dyna_nm(rear_abs, est), 0.0, capacity)
    steady = min(rear_steady_nm(REAR[0], y, at, est), rear_steady_nm(REAR[1], y, at, est))
    share = clip(steady, 0.0, capacity)
    release = min(mean_t_dyna_nm(rear_abs, est), 0.0)
    return clip(share + release, 0.0, capacity)
