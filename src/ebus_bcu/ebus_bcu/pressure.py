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

The controller is written once, in numba's subset of Python (ebus_msgs_py.kernels), on a valve
state's row (``rows.VS_*``: the command, how long it is held, the commands sent: their number
then the commands, newest first): `command_row`, `valve_for_target_row` and
`pressure_at_next_command_row` read the state at an offset of one row and write the new one at
an offset of another (or the same row at the same offset); `predicted_pressure_pa`,
`commands_in_transit` and `min_pulse_s` take numbers and the parameters (the record or the
kernel's view). `command`, `valve_for_target` and `pressure_at_next_command_pa` are their
wrappers on `ValveState` records.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from ebus_bcu import rows
from ebus_bcu.records import ValveState
from ebus_bcu.rows import VALVE_SIZE, VS_CMD, VS_HELD, VS_SENT, params_view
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


# --- the record API: ValveState records to rows, the row functions, back --------------------


def command(vs: ValveState, cmd: int, p: BcuParams) -> ValveState:
    """`command_row` on a record: valve state ``vs`` after commanding ``cmd``."""
    y = [0.0] * VALVE_SIZE
    command_row(rows.to_row(vs), 0, cmd, params_view(p, False)[0], y, 0)
    return rows.from_row(ValveState, y)


def valve_for_target(
    vs: ValveState,
    target_pa: float,
    pressure_pa: float,
    supply_pa: float,
    p: BcuParams,
    prefer_hold: bool = True,
) -> ValveState:
    """`valve_for_target_row` on a record: the next valve state after ``vs`` for a chamber
    pressure target."""
    y = [0.0] * VALVE_SIZE
    pv = params_view(p, False)[0]
    x = rows.to_row(vs)
    valve_for_target_row(x, 0, target_pa, pressure_pa, supply_pa, pv, bool(prefer_hold), y, 0)
    return rows.from_row(ValveState, y)


def pressure_at_next_command_pa(
    vs: ValveState, pressure_pa: float, supply_pa: float, p: BcuParams
) -> float:
    """`pressure_at_next_command_row` on a record."""
    pv = params_view(p, False)[0]
    return pressure_at_next_command_row(rows.to_row(vs), 0, pressure_pa, supply_pa, pv)


# --- the row functions ----------------------------------------------------------------------


def sent_at(x: Any, xat: int, k: int) -> float:
    """The command sent ``k`` cycles ago (0: the newest) by the valve whose state is at ``xat``
    of row ``x``; past the oldest one known, the oldest."""
    return x[xat + VS_SENT + 1 + min(k, int(x[xat + VS_SENT]) - 1)]


def pressure_at_next_command_row(
    x: Any, xat: int, pressure_pa: float, supply_pa: float, p: BcuParams
) -> float:
    """Chamber pressure when a command sent now starts acting (``valve_latency_s`` after the
    sample ``pressure_pa``) by the valve whose state is at ``xat`` of row ``x``: the sample
    carried through the commands in transit, oldest first (module docstring). A switch is
    charged only where it falls inside the window."""
    lat, cyc = p.valve_latency_s, p.cycle_s
    pa = pressure_pa
    for i in range(commands_in_transit(p), 0, -1):  # the command sent i cycles ago
        start, end = max(0.0, lat - i * cyc), lat - (i - 1) * cyc
        if end - start <= 1e-12:
            continue
        prev = sent_at(x, xat, i) if start > 0.0 else sent_at(x, xat, i - 1)
        pa = predicted_pressure_pa(sent_at(x, xat, i - 1), pa, supply_pa, prev, p, end - start)
    return pa


def predicted_pressure_pa(
    cmd: int,
    pressure_pa: float,
    supply_pa: float,
    prev_cmd: int,
    p: BcuParams,
    duration_s: float | None = None,
) -> float:
    """Pressure one cycle ahead if ``cmd`` is applied (gauge Pa); after ``duration_s`` if given.

    Orifice-flow shape: filling is choked (constant rate proportional to the absolute supply
    pressure) below the critical pressure ratio and falls off as an ellipse above it; exhaust is
    choked, so the absolute pressure decays exponentially (towards atmosphere).

    Row code too: a call without ``duration_s`` compiles with the default (numba resolves the
    ``is None`` when it compiles; no optional value at run time).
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
        pa = pressure_pa
        for _ in range(n):
            ratio = (pa + atm) / pr_sup
            if ratio <= CRITICAL_RATIO:
                flow = 1.0
            else:
                q = (ratio - CRITICAL_RATIO) / (1 - CRITICAL_RATIO)
                flow = math.sqrt(max(0.0, 1.0 - squared(q)))
            pa = min(supply_pa, pa + p.valve_inflate_rate_1_s * pr_sup * flow * flow_s / n)
        return pa
    return max(0.0, (pressure_pa + atm) * math.exp(-flow_s / p.valve_exhaust_tau_s) - atm)


def squared(q: float) -> float:
    """``q ** 2`` as Python computes it, compiled too: libm's pow, which is not always ``q * q``
    (1 ulp apart for about 1 value in 1,000). numba turns ``q ** 2`` and ``pow(q, 2.0)`` into
    ``q * q``; an exponent it cannot fold, ``2.0 + 0.0 * q`` (2.0 for every finite ``q``), keeps
    the pow. A non-finite ``q`` gives NaN (not inf): the fill law's ``max(0.0, 1.0 - ...)`` takes
    both to 0."""
    return q ** (2.0 + 0.0 * q)


def valve_for_target_row(
    x: Any,
    xat: int,
    target_pa: float,
    pressure_pa: float,
    supply_pa: float,
    p: BcuParams,
    prefer_hold: bool,
    y: Any,
    yat: int,
) -> None:
    """Next valve state for a chamber pressure target, from the valve state at ``xat`` of row
    ``x`` to the one written at ``yat`` of row ``y`` (`command_row`), from the pressure when a
    command sent now starts acting: hold within ``pressure_deadband_pa``; else a pulse towards
    the target once the error is at least ``valve_inflate_error_ratio``
    (``valve_exhaust_error_ratio``) times the step one minimum pulse of that state makes from
    there, else hold (module docstring); without ``prefer_hold``, the state nearest the target
    (ratio 0.5); inside a pulse, only a change towards less pressure (`command_row`)."""
    vs_cmd, vs_held = x[xat + VS_CMD], x[xat + VS_HELD]
    pressure_pa = pressure_at_next_command_row(x, xat, pressure_pa, supply_pa, p)
    err = target_pa - pressure_pa
    if abs(err) <= p.pressure_deadband_pa:
        command_row(x, xat, VALVE_HOLD, p, y, yat)
        return
    if err > 0.0:
        cmd, ratio = VALVE_INFLATE, p.valve_inflate_error_ratio
    else:
        cmd, ratio = VALVE_EXHAUST, p.valve_exhaust_error_ratio
    if not prefer_hold:
        ratio = NEAREST_STATE_RATIO
    elif vs_cmd == VALVE_HOLD and p.valve_hold_relax_s > 0.0:
        # a hold relaxes to the nearest state over valve_hold_relax_s: no lasting offset
        ratio += (NEAREST_STATE_RATIO - ratio) * min(1.0, vs_held / p.valve_hold_relax_s)
    after = predicted_pressure_pa(cmd, pressure_pa, supply_pa, vs_cmd, p, min_pulse_s(p))
    step = abs(after - pressure_pa)
    need = ratio * step
    cap = p.valve_hold_max_error_share * target_pa
    if prefer_hold and need > cap:  # a relative torque error bounded (low targets: snow, ice)
        need = max(cap, min(need, NEAREST_STATE_RATIO * step))
    command_row(x, xat, cmd if step > 0.0 and abs(err) >= need else VALVE_HOLD, p, y, yat)


def command_row(x: Any, xat: int, cmd: float, p: BcuParams, y: Any, yat: int) -> None:
    """Command a valve state directly, honouring the minimum pulse of the present one: the
    state at ``xat`` of row ``x``, the new one written at ``yat`` of row ``y`` (``x`` may be
    ``y`` with ``xat == yat``: in place; else the two must not overlap).

    Inside the minimum pulse only a change towards less pressure is taken (a release must not
    wait): cutting an inflate pulse short leaves the hold armature energised (its off-time was
    shorter than the solenoid delay), so in the history the cut pulse becomes what the valve
    does instead, the higher-pressure of the state before it and the new one (HOLD before,
    or the new command: EXHAUST -> INFLATE -> EXHAUST stays exhausting)."""
    vs_cmd, vs_held = x[xat + VS_CMD], x[xat + VS_HELD]
    if cmd == vs_cmd:
        send_row(x, xat, cmd, vs_held + p.cycle_s, 0, 0.0, p, y, yat)
    elif vs_held + 1e-12 >= min_pulse_s(p):
        send_row(x, xat, cmd, p.cycle_s, 0, 0.0, p, y, yat)
    elif cmd > vs_cmd:
        send_row(x, xat, vs_cmd, vs_held + p.cycle_s, 0, 0.0, p, y, yat)
    else:
        k, instead = 0, 0.0
        if vs_cmd == VALVE_INFLATE:
            k = round(vs_held / p.cycle_s)
            if k < int(x[xat + VS_SENT]):
                instead = float(max(x[xat + VS_SENT + 1 + k], cmd))
            else:
                k = 0  # the history is kept as it is
        send_row(x, xat, cmd, p.cycle_s, k, instead, p, y, yat)


def send_row(
    x: Any,
    xat: int,
    cmd: float,
    held_s: float,
    k: int,
    instead: float,
    p: BcuParams,
    y: Any,
    yat: int,
) -> None:
    """The state after sending ``cmd`` this cycle (held ``held_s``), written at ``yat`` of
    ``y``: ``cmd`` before the commands of the state at ``xat`` of ``x``, the ``k`` newest of
    them replaced by ``instead`` (`command_row`), trimmed to what is still in transit. Slots
    past the new length are cleared up to ``y``'s previous length (``y`` holds a valve state
    there, or zeros), so that the row is the record's (`rows.to_row`)."""
    n = max(1, commands_in_transit(p))
    top = int(y[yat + VS_SENT])
    length = min(n, int(x[xat + VS_SENT]) + 1)
    for j in range(length - 1, 0, -1):  # newest last: in place, each is read before written
        y[yat + VS_SENT + 1 + j] = instead if j - 1 < k else x[xat + VS_SENT + j]
    y[yat + VS_SENT + 1] = float(cmd)
    for j in range(length, top):
        y[yat + VS_SENT + 1 + j] = 0.0
    y[yat + VS_SENT] = float(length)
    y[yat + VS_CMD] = float(cmd)
    y[yat + VS_HELD] = held_s
