"""Actuation stage of the BCU step: a strategy's `Command` to valve states and the final motor
request.

Per wheel: a direct valve command is applied as is (an axle without any wheel-speed sensor
gets the driver pressure: inflate); otherwise the torque target becomes a chamber pressure
target (capped at the foot-valve pressure) and the valve state that reaches it best
(pressure.py: under the strategy's anti-lock control with its preference for hold); a target at the driver's pressure is a pass-through. A wheel-speed sensor judged
implausible is excluded for good: its wheel takes its axle partner's ABS flag and a torque
target from the partner's low-passed pneumatic torque (`unseen_wheel_torque_nm`: released
first, so that a wheel that locked unseen spins up, then close to the partner with a yaw-rate
correction), reached by a dithered valve (`dithered_valve`); docs/CONTROL.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ebus_bcu.laws import estimation as est
from ebus_bcu.laws.common import PRESSURE_REACHED_PA, clip, lowpass
from ebus_bcu.pressure import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE, command, valve_for_target
from ebus_bcu.records import B4, F4, N_WHEELS, ValveState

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


def dithered_valve(vs: ValveState, error_pa_s: float, p: BcuParams) -> tuple[ValveState, float]:
    """Valve state of a wheel without its sensor from its integrated pressure error: a pulse
    towards the target once the integral passes ``pressure_deadband_pa`` times
    ``sensor_fault_dither_s`` (then reset), else hold. One pulse moves a chamber by 10-25 kPa,
    more than the torque of a wheel without feedback should be off by: the nearest-state choice
    of `valve_for_target` parked it wherever its last pulse had left it (on snow 14 kPa, 15 % of
    the target, below), where this dithers around the target: right on average."""
    threshold = p.pressure_deadband_pa * p.sensor_fault_dither_s
    if error_pa_s > threshold:
        return command(vs, VALVE_INFLATE, p), 0.0
    if error_pa_s < -threshold:
        return command(vs, VALVE_EXHAUST, p), 0.0
    return command(vs, VALVE_HOLD, p), error_pa_s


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
    """New valve states and the actuation of one cycle (see the module docstring)."""
    supply, pressure = e.foot_valve_pressure_pa, inp.chamber_pressure_pa
    gains = p.brake_gain_nm_per_pa
    valves = list(valves_prev)
    p_target = [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        direct = cmd.valve_override[i]
        if e.axle_dead[i] or direct is not None:
            valve = VALVE_INFLATE if e.axle_dead[i] else direct
            valves[i] = command(valves[i], valve, p)
            p_target[i] = (
                supply if valve == VALVE_INFLATE else (pressure[i] if valve == VALVE_HOLD else 0.0)
            )
        else:
            target = cmd.torque_target_nm[i]
            tgt = target if target is not None else e.demand_nm[i]
            p_target[i] = min(est.pressure_for_torque_pa(tgt, gains[i], p), supply)
            if p_target[i] >= supply - PRESSURE_REACHED_PA:
                # the target is the driver's pressure: pass-through (de-energised valve)
                valves[i] = command(valves[i], VALVE_INFLATE, p)
            else:
                valves[i] = valve_for_target(
                    valves[i], p_target[i], pressure[i], supply, p, prefer_hold=abs_active[i]
                )
    partner = tuple(
        lowpass(
            partner_prev_nm[i],
            e.pneumatic_nm[est.AXLE_PARTNER[i]],
            p.sensor_fault_partner_tau_s,
            p.cycle_s,
        )
        for i in range(N_WHEELS)
    )
    active, error = list(abs_active), [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        j = est.AXLE_PARTNER[i]
        if e.excluded[i] and not e.excluded[j]:
            torque = unseen_wheel_torque_nm(i, partner[i], e.excluded_s[i], inp.yaw_rate_rad_s, p)
            tgt = est.pressure_for_torque_pa(torque, gains[i], p)
            p_target[i] = min(tgt, supply)
            error[i] = error_prev_pa_s[i] + (p_target[i] - pressure[i]) * p.cycle_s
            valves[i], error[i] = dithered_valve(valves_prev[i], error[i], p)
            active[i] = active[j]
    motor = clip(cmd.motor_request_nm, sup.shaft_min_nm, sup.shaft_max_nm)
    if not math.isfinite(motor):
        raise ValueError("BCU: motor torque request is not finite (check the inputs)")
    return tuple(valves), Actuation(tuple(p_target), tuple(active), motor, partner, tuple(error))
