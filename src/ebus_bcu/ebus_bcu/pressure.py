"""Chamber pressure control: from a pressure target to the 3-state valve (inflate/hold/exhaust).

The modulator valve only connects the chamber to the foot-valve line (inflate), shuts it (hold)
or vents it (exhaust). Per cycle the controller predicts the pressure each state would give at
the next sample with an orifice-shaped calibration of the chamber (choked filling at
``valve_inflate_rate_1_s`` times the absolute supply pressure, choked exhaust with
``valve_exhaust_tau_s`` on the absolute pressure), charging the
solenoid's switching time as lost flow time when the state changes, and picks the state whose
prediction is nearest the target; within ``pressure_deadband_pa`` of the target it holds.
The prediction starts from the pressure the present state will have reached when a new command
acts (``valve_latency_s`` after the sample: solenoid and sample-to-command time): without it, a
command one cycle late (as on a free-running bus) made the front-axle ABS oscillate.
A state, once commanded, is kept at least ``valve_min_pulse_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ebus_bcu.params import BcuParams
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

CRITICAL_RATIO = 0.528  # critical pressure ratio of air (gamma = 1.4)


@dataclass(frozen=True)
class ValveState:
    """Last valve command of one wheel and how long it has been kept (s)."""

    cmd: int = VALVE_INFLATE
    held_s: float = 0.0


def predicted_pressure_pa(
    cmd: int,
    pressure_pa: float,
    supply_pa: float,
    prev_cmd: int,
    p: BcuParams,
    duration_s: float | None = None,
) -> float:
    """Pressure one cycle ahead if ``cmd`` is applied (gauge Pa).

    Orifice-flow shape: filling is choked (constant rate proportional to the absolute supply
    pressure) below the critical pressure ratio and falls off as an ellipse above it; exhaust is
    choked, so the absolute pressure decays exponentially (towards atmosphere).
    """
    if cmd == VALVE_HOLD:
        return pressure_pa
    span = p.cycle_s if duration_s is None else duration_s
    flow_s = span - (p.valve_switch_s if cmd != prev_cmd else 0.0)
    flow_s = max(flow_s, 0.0)
    atm = p.atmospheric_pressure_pa
    if cmd == VALVE_INFLATE:
        if supply_pa <= pressure_pa:
            return pressure_pa  # the line cannot fill the chamber above its own pressure
        n = 4  # a few sub-steps of the fill law over one cycle
        pr_sup = supply_pa + atm
        x = pressure_pa
        for _ in range(n):
            ratio = (x + atm) / pr_sup
            if ratio <= CRITICAL_RATIO:
                flow = 1.0
            else:
                flow = math.sqrt(
                    max(0.0, 1.0 - ((ratio - CRITICAL_RATIO) / (1 - CRITICAL_RATIO)) ** 2)
                )
            x = min(supply_pa, x + p.valve_inflate_rate_1_s * pr_sup * flow * flow_s / n)
        return x
    return max(0.0, (pressure_pa + atm) * math.exp(-flow_s / p.valve_exhaust_tau_s) - atm)


def valve_for_target(
    vs: ValveState, target_pa: float, pressure_pa: float, supply_pa: float, p: BcuParams
) -> ValveState:
    """Next valve state for a chamber pressure target."""
    if vs.held_s + 1e-12 < p.valve_min_pulse_s:
        return ValveState(vs.cmd, vs.held_s + p.cycle_s)
    if p.valve_latency_s > 0.0:  # the present state still acts until the new one arrives
        pressure_pa = predicted_pressure_pa(
            vs.cmd, pressure_pa, supply_pa, vs.cmd, p, p.valve_latency_s
        )
    hold_err = abs(target_pa - pressure_pa)
    if hold_err <= p.pressure_deadband_pa:
        return command(vs, VALVE_HOLD, p)
    best, best_err = VALVE_HOLD, hold_err
    for cmd in (VALVE_INFLATE, VALVE_EXHAUST):
        err = abs(target_pa - predicted_pressure_pa(cmd, pressure_pa, supply_pa, vs.cmd, p))
        if err < best_err:
            best, best_err = cmd, err
    return command(vs, best, p)


def command(vs: ValveState, cmd: int, p: BcuParams) -> ValveState:
    """Command a valve state directly, honouring the minimum pulse of the present one."""
    if cmd != vs.cmd and vs.held_s + 1e-12 < p.valve_min_pulse_s:
        return ValveState(vs.cmd, vs.held_s + p.cycle_s)
    if cmd == vs.cmd:
        return ValveState(cmd, vs.held_s + p.cycle_s)
    return ValveState(cmd, p.cycle_s)
