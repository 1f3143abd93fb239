"""Actuation stage of the BCU step: a strategy's `Command` to valve states and the final motor
request.

Per wheel: a direct valve command is applied as is (an axle without any wheel-speed sensor
gets the driver pressure: inflate); otherwise the torque target becomes a chamber pressure
target (capped at the foot-valve pressure) and the valve state that reaches it best
(pressure.py: under the strategy's anti-lock control with its preference for hold); a target
at the driver's pressure is a pass-through. A wheel-speed sensor judged implausible is excluded
for good: its wheel takes its axle partner's ABS flag and a torque target from the partner's
low-passed pneumatic torque (`unseen_wheel_torque_nm`: released first, so that a wheel that
locked unseen spins up, then close to the partner with a yaw-rate correction), reached by a
dithered valve (`dithered_valve`); docs/CONTROL.md.

The stage is written once, in numba's subset of Python (ebus_msgs_py.kernels): `actuate_row` on
the rows of the BCU's state (the valve states, the control memory), the `Command`, the
`Estimate`, the `Supervision` and the inputs, writing the valve states and an `Actuation` row
(``ACT_*``, generated from its field list); `actuate` is its wrapper on the records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ebus_bcu import rows
from ebus_bcu.laws.common import PRESSURE_REACHED_PA, clip, lowpass
from ebus_bcu.laws.estimation import AXLE_PARTNER, pressure_for_torque_pa
from ebus_bcu.pressure import (
    VALVE_EXHAUST,
    VALVE_HOLD,
    VALVE_INFLATE,
    command_row,
    valve_for_target_row,
)
from ebus_bcu.records import B4, F4, N_WHEELS, ValveState
from ebus_bcu.rows import (
    CM_ABS_ACTIVE,
    CM_PARTNER_TORQUE,
    CM_UNSEEN_ERROR,
    CMD_MOTOR_REQUEST,
    CMD_TORQUE_TARGET,
    CMD_VALVE_OVERRIDE,
    CONTROL_SIZE,
    SUP_SHAFT_MAX,
    SUP_SHAFT_MIN,
    U_CHAMBER,
    U_YAW,
    VALVE_SIZE,
    params_view,
)
from ebus_bcu.stages.estimate import (
    E_AXLE_DEAD,
    E_DEMAND,
    E_EXCLUDED,
    E_EXCLUDED_S,
    E_PNEUMATIC,
    E_SUPPLY,
)

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Command, Estimate, Supervision


LEFT = (0, 2)  # fl, rl


@dataclass(frozen=True)
class Actuation:
    """What reaches the actuators this cycle."""

    pressure_target_pa: F4
    abs_active: B4  # the strategy's flags, an excluded wheel's replaced by its partner's
    motor_request_nm: float  # shaft, + drives, - regen, within the supervision's limits
    partner_torque_nm: F4  # each wheel's axle partner's pneumatic torque, low-passed
    unseen_error_pa_s: F4  # a wheel without its sensor: its pressure error, integrated


_ACT = rows.layout(Actuation)
ACTUATION_SIZE = _ACT.size
ACT_PRESSURE_TARGET = _ACT.at("pressure_target_pa")
ACT_ABS_ACTIVE = _ACT.at("abs_active")
ACT_MOTOR_REQUEST = _ACT.at("motor_request_nm")
ACT_PARTNER_TORQUE = _ACT.at("partner_torque_nm")
ACT_UNSEEN_ERROR = _ACT.at("unseen_error_pa_s")

MOTOR_NOT_FINITE = "BCU: motor torque request is not finite (check the inputs)"


# --- the record API: the records to rows, the row functions, back ---------------------------


def actuate(
    valves_prev: tuple[ValveState, ...],
    cmd: Command,
    abs_active: B4,
    partner_prev_nm: F4,
    error_prev_pa_s: F4,
    e: Estimate,
    sup: Supervision,
    inp: BcuInputs,
    p: BcuParams,
) -> tuple[tuple[ValveState, ...], Actuation]:
    """New valve states and the actuation of one cycle (see the module docstring): `actuate_row`
    on the records (ValueError if the motor request is not finite)."""
    memory_at = N_WHEELS * VALVE_SIZE  # the valve states, then what actuate reads of the memory
    x = [0.0] * (memory_at + CONTROL_SIZE)
    for i in range(N_WHEELS):
        rows.put(x, i * VALVE_SIZE, valves_prev[i])
        x[memory_at + CM_ABS_ACTIVE + i] = 1.0 if abs_active[i] else 0.0
        x[memory_at + CM_PARTNER_TORQUE + i] = float(partner_prev_nm[i])
        x[memory_at + CM_UNSEEN_ERROR + i] = float(error_prev_pa_s[i])
    y, act = list(x), [0.0] * ACTUATION_SIZE
    u, est, c, s = rows.to_row(inp), rows.to_row(e), rows.to_row(cmd), rows.to_row(sup)
    actuate_row(x, y, 0, memory_at, c, est, s, u, params_view(p, False)[0], act)
    valves = tuple(rows.from_row(ValveState, y, i * VALVE_SIZE) for i in range(N_WHEELS))
    return valves, rows.from_row(Actuation, act)


def dithered_valve(vs: ValveState, error_pa_s: float, p: BcuParams) -> tuple[ValveState, float]:
    """`dithered_valve_row` on a record: (the new valve state, the integrated error kept)."""
    y = [0.0] * VALVE_SIZE
    error = dithered_valve_row(rows.to_row(vs), 0, error_pa_s, params_view(p, False)[0], y, 0)
    return rows.from_row(ValveState, y), error


# --- the row functions ----------------------------------------------------------------------


def actuate_row(
    x: Any,
    y: Any,
    valves_at: int,
    memory_at: int,
    cmd: Any,
    est: Any,
    sup: Any,
    u: Any,
    p: BcuParams,
    act: Any,
) -> None:
    """New valve states and the actuation of one cycle (the module docstring): wheel i's valve
    state before the cycle at ``valves_at + i * VALVE_SIZE`` of ``x``, the new one written at
    the same offset of ``y``; the strategy's flags, the partners' low-passed torques and the
    integrated errors of this cycle's control memory at ``memory_at`` of ``y`` (``CM_*``);
    ``cmd``, ``est``, ``sup``, ``u`` the rows of the `Command`, `Estimate`, `Supervision` and
    `BcuInputs`; the `Actuation` row written to ``act``. ValueError if the motor request is not
    finite (`MOTOR_NOT_FINITE`)."""
    supply = est[E_SUPPLY]
    for i in range(N_WHEELS):
        at = valves_at + i * VALVE_SIZE
        direct = cmd[CMD_VALVE_OVERRIDE + i]
        dead = est[E_AXLE_DEAD + i] != 0.0
        if dead or direct == direct:  # NaN: no direct command
            valve = VALVE_INFLATE if dead else direct
            command_row(x, at, valve, p, y, at)
            pressure = u[U_CHAMBER + i]
            target_pa = (
                supply if valve == VALVE_INFLATE else (pressure if valve == VALVE_HOLD else 0.0)
            )
            act[ACT_PRESSURE_TARGET + i] = target_pa
        else:
            target = cmd[CMD_TORQUE_TARGET + i]
            tgt = target if target == target else est[E_DEMAND + i]  # NaN: the driver's demand
            target_pa = min(pressure_for_torque_pa(tgt, p.brake_gain_nm_per_pa[i], p), supply)
            act[ACT_PRESSURE_TARGET + i] = target_pa
            if target_pa >= supply - PRESSURE_REACHED_PA:
                # the target is the driver's pressure: pass-through (de-energised valve)
                command_row(x, at, VALVE_INFLATE, p, y, at)
            else:
                prefer_hold = y[memory_at + CM_ABS_ACTIVE + i] != 0.0
                pressure = u[U_CHAMBER + i]
                valve_for_target_row(x, at, target_pa, pressure, supply, p, prefer_hold, y, at)
    for i in range(N_WHEELS):
        act[ACT_PARTNER_TORQUE + i] = lowpass(
            y[memory_at + CM_PARTNER_TORQUE + i],
            est[E_PNEUMATIC + AXLE_PARTNER[i]],
            p.sensor_fault_partner_tau_s,
            p.cycle_s,
        )
        act[ACT_ABS_ACTIVE + i] = y[memory_at + CM_ABS_ACTIVE + i]
        act[ACT_UNSEEN_ERROR + i] = 0.0
    for i in range(N_WHEELS):
        j = AXLE_PARTNER[i]
        if est[E_EXCLUDED + i] != 0.0 and est[E_EXCLUDED + j] == 0.0:
            unseen_wheel_row(x, y, valves_at, memory_at, i, est, u, p, act)
    motor = clip(cmd[CMD_MOTOR_REQUEST], sup[SUP_SHAFT_MIN], sup[SUP_SHAFT_MAX])
    if not math.isfinite(motor):
        raise ValueError(MOTOR_NOT_FINITE)
    act[ACT_MOTOR_REQUEST] = motor


def unseen_wheel_row(
    x: Any, y: Any, valves_at: int, memory_at: int, i: int, est: Any, u: Any, p: BcuParams, act: Any
) -> None:
    """Wheel i without its sensor, its axle partner's seen (`actuate_row`'s rows): the pressure
    target from the partner's low-passed torque (`unseen_wheel_torque_nm`, in ``act`` already),
    its error integrated, the valve dithered from its state before the cycle (`dithered_valve_row`:
    over the state `actuate_row` wrote), the partner's ABS flag."""
    at = valves_at + i * VALVE_SIZE
    torque = unseen_wheel_torque_nm(
        i, act[ACT_PARTNER_TORQUE + i], est[E_EXCLUDED_S + i], u[U_YAW], p
    )
    target_pa = min(pressure_for_torque_pa(torque, p.brake_gain_nm_per_pa[i], p), est[E_SUPPLY])
    act[ACT_PRESSURE_TARGET + i] = target_pa
    error = y[memory_at + CM_UNSEEN_ERROR + i] + (target_pa - u[U_CHAMBER + i]) * p.cycle_s
    act[ACT_UNSEEN_ERROR + i] = dithered_valve_row(x, at, error, p, y, at)
    act[ACT_ABS_ACTIVE + i] = act[ACT_ABS_ACTIVE + AXLE_PARTNER[i]]


def unseen_wheel_torque_nm(
    i: int, partner_nm: float, excluded_s: float, yaw_rate_rad_s: float, p: BcuParams
) -> float:
    """Brake torque of wheel i without its sensor, from its axle partner's low-passed torque,
    ``excluded_s`` after the exclusion: ``sensor_fault_release_ratio`` of it for
    ``sensor_fault_release_s`` (an unseen wheel that locked before the exclusion spins up), then
    ``sensor_fault_pressure_ratio`` of it plus a yaw-rate correction (``sensor_fault_yaw_gain_nm_s``
    times the yaw rate, towards the side that stops the turn: a left wheel braked less than its
    partner turns the bus right, negative yaw rate, and gets more), kept between
    ``sensor_fault_release_ratio`` and ``sensor_fault_max_ratio`` of the partner's."""
    if excluded_s < p.sensor_fault_release_s:
        return p.sensor_fault_release_ratio * partner_nm
    side = 1.0 if i in LEFT else -1.0
    torque = (
        p.sensor_fault_pressure_ratio * partner_nm
        - side * p.sensor_fault_yaw_gain_nm_s * yaw_rate_rad_s
    )
    return clip(
        torque, p.sensor_fault_release_ratio * partner_nm, p.sensor_fault_max_ratio * partner_nm
    )


def dithered_valve_row(
    x: Any, xat: int, error_pa_s: float, p: BcuParams, y: Any, yat: int
) -> float:
    """Valve state of a wheel without its sensor from its integrated pressure error (the state
    at ``xat`` of ``x``, the new one written at ``yat`` of ``y``; returns the error kept): a
    pulse towards the target once the integral passes ``pressure_deadband_pa`` times
    ``sensor_fault_dither_s`` (then reset), else hold. One pulse moves a chamber by 10-25 kPa,
    more than the torque of a wheel without feedback should be off by: the nearest-state choice
    of `valve_for_target` parked it wherever its last pulse had left it (on snow 14 kPa, 15 % of
    the target, below), where this dithers around the target: right on average."""
    threshold = p.pressure_deadband_pa * p.sensor_fault_dither_s
    if error_pa_s > threshold:
        command_row(x, xat, VALVE_INFLATE, p, y, yat)
        return 0.0
    if error_pa_s < -threshold:
        command_row(x, xat, VALVE_EXHAUST, p, y, yat)
        return 0.0
    command_row(x, xat, VALVE_HOLD, p, y, yat)
    return error_pa_s
