"""Chamber pressure control: from a pressure target to the 3-state valve (inflate/hold/exhaust).

The modulator valve connects the chamber to the foot-valve line (inflate), shuts it (hold) or
vents it (exhaust). Per cycle the controller predicts the pressure each state would give one
cycle after it starts acting, with an orifice-shaped calibration of the chamber (choked filling
at ``valve_inflate_rate_1_s`` times the absolute supply pressure, choked exhaust with
``valve_exhaust_tau_s``), charging ``valve_switch_s`` as lost flow time when the state changes.
Within ``pressure_deadband_pa`` of the target it holds. Under anti-lock control it prefers hold:
a pulse fires only once the error is ``valve_inflate_error_ratio`` (``valve_exhaust_error_ratio``)
times the step one minimum pulse makes (0.5: the state nearest the target, which chattered
around every target and drew air with each re-inflate), the band at most
``valve_hold_max_error_share`` of the target and never narrower than the nearest state's, and
a hold relaxes the ratios to the nearest state's over ``valve_hold_relax_s`` so that the band
leaves no lasting offset. Outside anti-lock control the valve takes the nearest state, so that
blending and the driver's pressure are followed. docs/CONTROL.md says why and what it buys.

Commands in transit: a command acts ``valve_latency_s`` (L: sample to command, solenoid, hose)
after the pressure sample, for one cycle T, so the chamber the new command starts from is the
sample carried through the commands already sent that still act within L (ceil(L / T) of them;
the command sent i cycles ago acts over [L - i T, L - (i - 1) T]): `ValveState.sent`. A state,
once commanded, is kept at least ``valve_min_pulse_s`` and longer than the solenoid delay
``valve_solenoid_delay_s``: a coil that returns before its armature moved leaves it where it
was (plant pneumatics.py), so a shorter pulse would do nothing while the prediction counted it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ebus_bcu.records import ValveState
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams

CRITICAL_RATIO = 0.528  # critical pressure ratio of air (gamma = 1.4)
# a pulse fires once the error is half its step: the state nearest the target after the pulse
NEAREST_STATE_RATIO = 0.5


def commands_in_transit(p: BcuParams) -> int:
    """How many commands already sent still act within ``valve_latency_s`` of a sample."""
    return math.ceil(p.valve_latency_s / p.cycle_s - 1e-9)


def min_pulse_s(p: BcuParams) -> float:
    """Shortest time a commanded state is kept: ``valve_min_pulse_s``, and a whole number of
    cycles longer than the solenoid delay (the armature moves only after the coil has stayed
    changed for longer than the delay)."""
    if p.valve_solenoid_delay_s <= 0.0:
        return p.valve_min_pulse_s
    cycles = math.floor(p.valve_solenoid_delay_s / p.cycle_s + 1e-9) + 1
    return max(p.valve_min_pulse_s, cycles * p.cycle_s)


def _sent(vs: ValveState, cmd: int, held_s: float, p: BcuParams) -> ValveState:
    """The state after sending ``cmd`` this cycle (history trimmed to what is still in transit)."""
    n = max(1, commands_in_transit(p))
    return ValveState(cmd, held_s, ((cmd, *vs.sent))[:n])


def pressure_at_next_command_pa(
    vs: ValveState, pressure_pa: float, supply_pa: float, p: BcuParams
) -> float:
    """Chamber pressure when a command sent now starts acting (``valve_latency_s`` after the
    sample ``pressure_pa``): the sample carried through the commands in transit, oldest first
    (module docstring). A switch is charged only where it falls inside the window."""
    lat, cyc = p.valve_latency_s, p.cycle_s
    n = commands_in_transit(p)
    hist = vs.sent + (vs.sent[-1],) * max(0, n + 1 - len(vs.sent))  # pad with the oldest known
    x = pressure_pa
    for i in range(n, 0, -1):  # the command sent i cycles ago
        start, end = max(0.0, lat - i * cyc), lat - (i - 1) * cyc
        if end - start <= 1e-12:
            continue
        prev = hist[i] if start > 0.0 else hist[i - 1]
        x = predicted_pressure_pa(hist[i - 1], x, supply_pa, prev, p, end - start)
    return x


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
    vs: ValveState,
    target_pa: float,
    pressure_pa: float,
    supply_pa: float,
    p: BcuParams,
    prefer_hold: bool = True,
) -> ValveState:
    """Next valve state for a chamber pressure target, from the pressure when a command sent
    now starts acting: hold within ``pressure_deadband_pa``; else a pulse towards the target
    once the error is at least ``valve_inflate_error_ratio`` (``valve_exhaust_error_ratio``)
    times the step one minimum pulse of that state makes from there, else hold (module
    docstring); without ``prefer_hold``, the state nearest the target (ratio 0.5); inside a
    pulse, only a change towards less pressure (`command`)."""
    pressure_pa = pressure_at_next_command_pa(vs, pressure_pa, supply_pa, p)
    err = target_pa - pressure_pa
    if abs(err) <= p.pressure_deadband_pa:
        return command(vs, VALVE_HOLD, p)
    if err > 0.0:
        cmd, ratio = VALVE_INFLATE, p.valve_inflate_error_ratio
    else:
        cmd, ratio = VALVE_EXHAUST, p.valve_exhaust_error_ratio
    if not prefer_hold:
        ratio = NEAREST_STATE_RATIO
    elif vs.cmd == VALVE_HOLD and p.valve_hold_relax_s > 0.0:
        # a hold relaxes to the nearest state over valve_hold_relax_s: no lasting offset
        ratio += (NEAREST_STATE_RATIO - ratio) * min(1.0, vs.held_s / p.valve_hold_relax_s)
    after = predicted_pressure_pa(cmd, pressure_pa, supply_pa, vs.cmd, p, min_pulse_s(p))
    step = abs(after - pressure_pa)
    need = ratio * step
    cap = p.valve_hold_max_error_share * target_pa
    if prefer_hold and need > cap:  # a relative torque error bounded (low targets: snow, ice)
        need = max(cap, min(need, NEAREST_STATE_RATIO * step))
    return command(vs, cmd if step > 0.0 and abs(err) >= need else VALVE_HOLD, p)


def command(vs: ValveState, cmd: int, p: BcuParams) -> ValveState:
    """Command a valve state directly, honouring the minimum pulse of the present one.

    Inside the minimum pulse only a change towards less pressure is taken (a release must not
    wait): cutting an inflate pulse short leaves the hold armature energised (its off-time was
    shorter than the solenoid delay), so in the history the cut pulse becomes what the valve
    does instead, the higher-pressure of the state before it and the new one (HOLD before,
    or the new command: EXHAUST -> INFLATE -> EXHAUST stays exhausting)."""
    if cmd == vs.cmd:
        return _sent(vs, cmd, vs.held_s + p.cycle_s, p)
    if vs.held_s + 1e-12 >= min_pulse_s(p):
        return _sent(vs, cmd, p.cycle_s, p)
    if cmd > vs.cmd:
        return _sent(vs, vs.cmd, vs.held_s + p.cycle_s, p)
    sent = vs.sent
    if vs.cmd == VALVE_INFLATE:
        k = round(vs.held_s / p.cycle_s)
        if k < len(sent):
            instead = max(sent[k], cmd)
            sent = (instead,) * k + sent[k:]
    return _sent(ValveState(vs.cmd, vs.held_s, sent), cmd, p.cycle_s, p)
