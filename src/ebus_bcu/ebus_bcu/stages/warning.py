"""Warning stage of the BCU step: the ABS warning signal (UN R13 Annex 13 para 4.1).

The lamp (`WarningVerdict.lamp`, BCU_Status.AbsWarningLamp) is lit from the first cycle until
the self-check passes (every wheel-speed sensor plausible for ``warning_sensor_check_s`` and each
modulator cycled once by `valve_cycle`), and again, latched until the BCU restarts, on a
wheel-speed sensor fault (a sensor the estimator excludes) or a modulator fault (a chamber whose
pressure does not follow its valve command for ``warning_modulator_fault_s``, judged by
`follows`). An MCU or VCU loss is no ABS fault: it does not light the lamp. ``no_abs`` never
cycles its valves, so its lamp stays lit (it has no ABS to announce as working).

`valve_cycle` pulses hold then exhaust on each empty chamber in turn while the pedal is
released: no air, no torque. `follows` compares the last two chamber pressure samples with what
the valve calibration predicts (`pressure.predicted_pressure_pa`) for a command that acted over
the whole sample interval.

Our reading of para 4.1 and the rows that test it: docs/R13.md, "ABS warning signal".
Pressures gauge (Pa), valve commands as in ebus_msgs_py.constants (+1 inflate, 0 hold, -1 exhaust).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from ebus_bcu.pressure import commands_in_transit, min_pulse_s, predicted_pressure_pa
from ebus_bcu.records import N_WHEELS, WarningState
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Estimate

#: The power-up modulator cycle: (wheel, valve command) steps, one after the other.
VALVE_CYCLE = tuple((w, c) for w in range(N_WHEELS) for c in (VALVE_HOLD, VALVE_EXHAUST))
_EPS_S = 1e-9  # time comparisons of sums of cycles


@dataclass(frozen=True)
class WarningVerdict:
    """This cycle's verdict."""

    lamp: bool  # the ABS warning signal is lit
    self_check_passed: bool
    sensor_fault: bool  # a wheel-speed sensor is excluded
    modulator_fault_mask: int  # bit i = wheel i (fl, fr, rl, rr): pressure does not follow


def valve_cycle(
    state: WarningState, braking: bool, p: BcuParams
) -> tuple[WarningState, tuple[int, int] | None]:
    """The power-up modulator cycle: the (wheel, command) to apply this cycle, or None.

    Runs while the driver does not brake; a brake application before it is complete restarts it
    (from the first step) at the next release. Each step lasts ``warning_pulse_s``, at least
    the minimum valve pulse."""
    if state.cycle_step >= len(VALVE_CYCLE):
        return state, None
    if braking:
        return replace(state, cycle_step=0, cycle_step_s=0.0), None
    step_s = max(p.warning_pulse_s, min_pulse_s(p), p.cycle_s)
    held = state.cycle_step_s + p.cycle_s
    nxt, held = (state.cycle_step + 1, 0.0) if held >= step_s - _EPS_S else (state.cycle_step, held)
    return replace(state, cycle_step=nxt, cycle_step_s=held), VALVE_CYCLE[state.cycle_step]


def follows(
    sent: Sequence[int], prev_pa: float, now_pa: float, supply_pa: float, p: BcuParams
) -> bool | None:
    """Whether a chamber followed its valve command from the sample ``prev_pa`` to ``now_pa``
    (one cycle); None when not judged (module docstring). ``sent``: the commands sent, newest
    first; ``supply_pa`` the foot-valve pressure at ``prev_pa``."""
    n = commands_in_transit(p) + 1
    if len(sent) < n or any(c != sent[0] for c in sent[:n]):
        return None  # the command changed within the interval: no clean expectation
    cmd, change = sent[0], now_pa - prev_pa
    if cmd == VALVE_HOLD:
        return abs(change) <= p.warning_hold_tolerance_pa
    expected = predicted_pressure_pa(cmd, prev_pa, supply_pa, cmd, p) - prev_pa
    if abs(expected) < p.warning_follow_min_change_pa:
        return None  # a chamber near its end pressure: the change drowns in the sensor noise
    return change / expected >= p.warning_follow_ratio


def update(
    state: WarningState,
    inp: BcuInputs,
    e: Estimate,
    valve_cmd: Sequence[int],
    p: BcuParams,
) -> tuple[WarningState, WarningVerdict]:
    """One cycle of the lamp logic (module docstring); ``valve_cmd`` the commands sent this
    cycle (after the modulator cycle), ``state`` after `valve_cycle`."""
    r = p.wheel_radius_m
    signal = all(
        not e.excluded[i] and abs(inp.wheel_speed_rad_s[i]) * r > p.warning_sensor_signal_mps
        for i in range(N_WHEELS)
    )
    sensors_ok_s = state.sensors_ok_s + p.cycle_s if signal else 0.0
    pressure = tuple(float(x) for x in inp.chamber_pressure_pa)
    mismatch, faulty = list(state.mismatch_s), list(state.modulator_fault)
    if state.pressure_prev_pa is not None:
        for i in range(N_WHEELS):
            ok = follows(
                state.sent[i], state.pressure_prev_pa[i], pressure[i], state.supply_prev_pa, p
            )
            if ok is None:
                continue
            mismatch[i] = 0.0 if ok else mismatch[i] + p.cycle_s
            faulty[i] = faulty[i] or mismatch[i] >= p.warning_modulator_fault_s - _EPS_S
    keep = commands_in_transit(p) + 1
    sent = tuple(((int(valve_cmd[i]), *state.sent[i]))[:keep] for i in range(N_WHEELS))
    sensor_fault = any(e.excluded)
    latched = state.latched or sensor_fault or any(faulty)
    cycled = state.cycle_step >= len(VALVE_CYCLE)
    checked = state.checked or (
        cycled and not latched and sensors_ok_s >= p.warning_sensor_check_s - _EPS_S
    )
    new_state = WarningState(
        sensors_ok_s=sensors_ok_s,
        cycle_step=state.cycle_step,
        cycle_step_s=state.cycle_step_s,
        checked=checked,
        latched=latched,
        mismatch_s=tuple(mismatch),
        modulator_fault=tuple(faulty),
        pressure_prev_pa=pressure,
        supply_prev_pa=float(inp.foot_valve_pressure_pa),
        sent=sent,
    )
    mask = sum(1 << i for i in range(N_WHEELS) if faulty[i])
    return new_state, WarningVerdict(latched or not checked, checked, sensor_fault, mask)
