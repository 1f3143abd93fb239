"""Chamber pressure control: from a pressure target to the 3-state valve (inflate/hold/exhaust).

The modulator valve only connects the chamber to the foot-valve line (inflate), shuts it (hold)
or vents it (exhaust). Per cycle the controller predicts the pressure each state would give at
the next sample with a first-order calibration of the chamber (towards the supply pressure with
``valve_inflate_tau_s``, towards atmosphere with ``valve_exhaust_tau_s``), charging the
solenoid's switching time as lost flow time when the state changes, and picks the state whose
prediction is nearest the target; it holds unless that gains more than ``pressure_deadband_pa``.
A state, once commanded, is kept at least ``valve_min_pulse_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ebus_bcu.params import BcuParams

VALVE_INFLATE, VALVE_HOLD, VALVE_EXHAUST = 1, 0, -1  # = ebus_msgs_py.topics (rclpy-free copy)


@dataclass(frozen=True)
class ValveState:
    """Last valve command of one wheel and how long it has been kept (s)."""

    cmd: int = VALVE_INFLATE
    held_s: float = 0.0


def predicted_pressure_pa(
    cmd: int, pressure_pa: float, supply_pa: float, prev_cmd: int, p: BcuParams
) -> float:
    """Pressure one cycle ahead if ``cmd`` is applied (gauge Pa)."""
    if cmd == VALVE_HOLD:
        return pressure_pa
    flow_s = p.cycle_s - (p.valve_switch_s if cmd != prev_cmd else 0.0)
    flow_s = max(flow_s, 0.0)
    if cmd == VALVE_INFLATE:
        if supply_pa <= pressure_pa:
            return pressure_pa  # check valve behaviour: the line cannot fill above its supply
        return supply_pa + (pressure_pa - supply_pa) * math.exp(-flow_s / p.valve_inflate_tau_s)
    return pressure_pa * math.exp(-flow_s / p.valve_exhaust_tau_s)


def valve_for_target(
    vs: ValveState, target_pa: float, pressure_pa: float, supply_pa: float, p: BcuParams
) -> ValveState:
    """Next valve state for a chamber pressure target."""
    if vs.held_s + 1e-12 < p.valve_min_pulse_s:
        return ValveState(vs.cmd, vs.held_s + p.cycle_s)
    best, best_err = VALVE_HOLD, abs(target_pa - pressure_pa)
    hold_err = best_err
    for cmd in (VALVE_INFLATE, VALVE_EXHAUST):
        err = abs(target_pa - predicted_pressure_pa(cmd, pressure_pa, supply_pa, vs.cmd, p))
        if err < best_err:
            best, best_err = cmd, err
    if best != VALVE_HOLD and hold_err - best_err < p.pressure_deadband_pa:
        best = VALVE_HOLD
    return command(vs, best, p)


def command(vs: ValveState, cmd: int, p: BcuParams) -> ValveState:
    """Command a valve state directly, honouring the minimum pulse of the present one."""
    if cmd != vs.cmd and vs.held_s + 1e-12 < p.valve_min_pulse_s:
        return ValveState(vs.cmd, vs.held_s + p.cycle_s)
    if cmd == vs.cmd:
        return ValveState(cmd, vs.held_s + p.cycle_s)
    return ValveState(cmd, p.cycle_s)
