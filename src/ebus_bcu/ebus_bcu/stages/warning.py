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

The stage is written once, in numba's subset of Python (ebus_msgs_py.kernels), on flat rows
(ebus_bcu.rows): `valve_cycle_row`, `update_row` and `follows_row` work in place on the
`WarningState` row (``WS_*``; each wheel's commands sent a history at ``WS_SENT + i *
HISTORY_SIZE``), read the `BcuInputs` row (``U_*``) and the `Estimate` row (``E_*``,
stages/estimate.py) and write the `WarningVerdict` row (``WV_*``). `valve_cycle`, `follows` and
`update` are their record API (rows packed, the row function run interpreted, records unpacked).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ebus_bcu import rows
from ebus_bcu.pressure import commands_in_transit, min_pulse_s, predicted_pressure_pa
from ebus_bcu.records import N_WHEELS, WarningState
from ebus_bcu.rows import (
    HISTORY_CAPACITY,
    HISTORY_SIZE,
    U_CHAMBER,
    U_OMEGA,
    U_SUPPLY,
    WS_CHECKED,
    WS_CYCLE_STEP,
    WS_CYCLE_STEP_S,
    WS_LATCHED,
    WS_MISMATCH,
    WS_MODULATOR_FAULT,
    WS_PRESSURE_PREV,
    WS_SENSORS_OK,
    WS_SENT,
    WS_SUPPLY_PREV,
)
from ebus_bcu.stages.estimate import E_EXCLUDED
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs, Estimate

#: The power-up modulator cycle: (wheel, valve command) steps, one after the other.
VALVE_CYCLE = tuple((w, c) for w in range(N_WHEELS) for c in (VALVE_HOLD, VALVE_EXHAUST))
CYCLE_STEPS = len(VALVE_CYCLE)
NO_PULSE = (-1, 0)  # `valve_cycle_row`'s (wheel, command) when no step runs this cycle
#: `follows_row`'s verdicts: the chamber followed its command, did not, was not judged (None)
FOLLOWED, NOT_FOLLOWED, NOT_JUDGED = 1, 0, -1
_EPS_S = 1e-9  # time comparisons of sums of cycles


@dataclass(frozen=True)
class WarningVerdict:
    """This cycle's verdict."""

    lamp: bool  # the ABS warning signal is lit
    self_check_passed: bool
    sensor_fault: bool  # a wheel-speed sensor is excluded
    modulator_fault_mask: int  # bit i = wheel i (fl, fr, rl, rr): pressure does not follow


_VERDICT = rows.layout(WarningVerdict)
VERDICT_SIZE = _VERDICT.size
WV_LAMP = _VERDICT.at("lamp")
WV_SELF_CHECK_PASSED = _VERDICT.at("self_check_passed")
WV_SENSOR_FAULT = _VERDICT.at("sensor_fault")
WV_MODULATOR_FAULT_MASK = _VERDICT.at("modulator_fault_mask")


# --- the record API: the records to the rows, the row functions (interpreted), the records ---


def valve_cycle(
    state: WarningState, braking: bool, p: BcuParams
) -> tuple[WarningState, tuple[int, int] | None]:
    """The power-up modulator cycle: the (wheel, command) to apply this cycle, or None
    (`valve_cycle_row` on the records; ``state`` itself when its row did not change, as once the
    cycle is complete)."""
    x = rows.to_row(state)
    y = list(x)
    wheel, cmd = valve_cycle_row(y, 0, braking, rows.params_view(p, False)[0])
    new_state = state if y == x else rows.from_row(WarningState, y)
    return new_state, None if wheel < 0 else (wheel, cmd)


def follows(
    sent: Sequence[int], prev_pa: float, now_pa: float, supply_pa: float, p: BcuParams
) -> bool | None:
    """Whether a chamber followed its valve command from the sample ``prev_pa`` to ``now_pa``
    (one cycle); None when not judged (`follows_row` on a history of the commands ``sent``,
    newest first)."""
    history = [float(len(sent))] + [float(c) for c in sent]
    ok = follows_row(history, 0, prev_pa, now_pa, supply_pa, rows.params_view(p, False)[0])
    return None if ok == NOT_JUDGED else ok == FOLLOWED


def update(
    state: WarningState,
    inp: BcuInputs,
    e: Estimate,
    valve_cmd: Sequence[int],
    p: BcuParams,
) -> tuple[WarningState, WarningVerdict]:
    """One cycle of the lamp logic (module docstring); ``valve_cmd`` the commands sent this
    cycle (after the modulator cycle), ``state`` after `valve_cycle` (`update_row` on the
    records)."""
    y, verdict = rows.to_row(state), [0.0] * VERDICT_SIZE
    pk = rows.params_view(p, False)[0]
    update_row(y, 0, rows.to_row(inp), rows.to_row(e), list(valve_cmd), pk, verdict)
    return rows.from_row(WarningState, y), rows.from_row(WarningVerdict, verdict)


# --- the row functions ------------------------------------------------------------------------


def valve_cycle_row(y: Any, at: int, braking: bool, p: BcuParams) -> tuple[int, int]:
    """The power-up modulator cycle on the `WarningState` at offset ``at`` of row ``y`` (in
    place): the (wheel, command) to apply this cycle, or `NO_PULSE` (wheel -1).

    Runs while the driver does not brake; a brake application before it is complete restarts it
    (from the first step) at the next release. Each step lasts ``warning_pulse_s``, at least
    the minimum valve pulse."""
    step = y[at + WS_CYCLE_STEP]
    if step >= CYCLE_STEPS:
        return NO_PULSE
    if braking:
        y[at + WS_CYCLE_STEP] = 0.0
        y[at + WS_CYCLE_STEP_S] = 0.0
        return NO_PULSE
    step_s = max(p.warning_pulse_s, min_pulse_s(p), p.cycle_s)
    held = y[at + WS_CYCLE_STEP_S] + p.cycle_s
    if held >= step_s - _EPS_S:
        y[at + WS_CYCLE_STEP] = step + 1.0
        y[at + WS_CYCLE_STEP_S] = 0.0
    else:
        y[at + WS_CYCLE_STEP_S] = held
    return VALVE_CYCLE[int(step)]


def follows_row(
    sent: Any, at: int, prev_pa: float, now_pa: float, supply_pa: float, p: BcuParams
) -> int:
    """Whether a chamber followed its valve command from the sample ``prev_pa`` to ``now_pa``
    (one cycle): `FOLLOWED`, `NOT_FOLLOWED`, or `NOT_JUDGED` (module docstring). ``sent``: a row
    holding the history of the commands sent at ``at`` (its length, then the commands, newest
    first; ebus_bcu.rows); ``supply_pa`` the foot-valve pressure at ``prev_pa``."""
    n = commands_in_transit(p) + 1
    if sent[at] < n:
        return NOT_JUDGED
    newest = sent[at + 1]
    for k in range(1, n):
        if sent[at + 1 + k] != newest:
            return NOT_JUDGED  # the command changed within the interval: no clean expectation
    change = now_pa - prev_pa
    if newest == VALVE_HOLD:
        return FOLLOWED if abs(change) <= p.warning_hold_tolerance_pa else NOT_FOLLOWED
    cmd = int(newest)
    expected = predicted_pressure_pa(cmd, prev_pa, supply_pa, cmd, p) - prev_pa
    if abs(expected) < p.warning_follow_min_change_pa:
        return NOT_JUDGED  # a chamber near its end pressure: the change drowns in the sensor noise
    return FOLLOWED if change / expected >= p.warning_follow_ratio else NOT_FOLLOWED


def update_row(
    y: Any, at: int, u: Any, est: Any, valve_cmd: Any, p: BcuParams, verdict: Any
) -> None:
    """One cycle of the lamp logic (module docstring) in place on the `WarningState` at offset
    ``at`` of row ``y`` (after `valve_cycle_row`); ``u`` the `BcuInputs` row, ``est`` the
    `Estimate` row, ``valve_cmd`` the 4 commands sent this cycle (after the modulator cycle);
    the `WarningVerdict` row written to ``verdict``."""
    r = p.wheel_radius_m
    signal = True
    for i in range(N_WHEELS):
        if est[E_EXCLUDED + i] != 0.0 or not abs(u[U_OMEGA + i]) * r > p.warning_sensor_signal_mps:
            signal = False
    sensors_ok_s = y[at + WS_SENSORS_OK] + p.cycle_s if signal else 0.0
    judged = y[at + WS_PRESSURE_PREV] != 0.0
    any_faulty = False
    for i in range(N_WHEELS):
        mismatch = y[at + WS_MISMATCH + i]
        faulty = y[at + WS_MODULATOR_FAULT + i] != 0.0
        now_pa = u[U_CHAMBER + i]
        if judged:
            prev_pa = y[at + WS_PRESSURE_PREV + 1 + i]
            sent_at = at + WS_SENT + i * HISTORY_SIZE
            ok = follows_row(y, sent_at, prev_pa, now_pa, y[at + WS_SUPPLY_PREV], p)
            if ok != NOT_JUDGED:
                mismatch = 0.0 if ok == FOLLOWED else mismatch + p.cycle_s
                faulty = faulty or mismatch >= p.warning_modulator_fault_s - _EPS_S
        y[at + WS_MISMATCH + i] = mismatch
        y[at + WS_MODULATOR_FAULT + i] = 1.0 if faulty else 0.0
        any_faulty = any_faulty or faulty
    keep = commands_in_transit(p) + 1
    for i in range(N_WHEELS):
        push_history(y, at + WS_SENT + i * HISTORY_SIZE, float(int(valve_cmd[i])), keep)
    for i in range(N_WHEELS):  # after every wheel was judged against last cycle's samples
        y[at + WS_PRESSURE_PREV + 1 + i] = u[U_CHAMBER + i]
    y[at + WS_PRESSURE_PREV] = 1.0
    y[at + WS_SUPPLY_PREV] = u[U_SUPPLY]
    sensor_fault = False
    mask = 0
    for i in range(N_WHEELS):
        sensor_fault = sensor_fault or est[E_EXCLUDED + i] != 0.0
        if y[at + WS_MODULATOR_FAULT + i] != 0.0:
            mask += 1 << i
    latched = y[at + WS_LATCHED] != 0.0 or sensor_fault or any_faulty
    cycled = y[at + WS_CYCLE_STEP] >= CYCLE_STEPS
    checked = y[at + WS_CHECKED] != 0.0 or (
        cycled and not latched and sensors_ok_s >= p.warning_sensor_check_s - _EPS_S
    )
    y[at + WS_SENSORS_OK] = sensors_ok_s
    y[at + WS_CHECKED] = 1.0 if checked else 0.0
    y[at + WS_LATCHED] = 1.0 if latched else 0.0
    verdict[WV_LAMP] = 1.0 if latched or not checked else 0.0
    verdict[WV_SELF_CHECK_PASSED] = 1.0 if checked else 0.0
    verdict[WV_SENSOR_FAULT] = 1.0 if sensor_fault else 0.0
    verdict[WV_MODULATOR_FAULT_MASK] = float(mask)


def push_history(h: Any, at: int, cmd: float, keep: int) -> None:
    """Put ``cmd`` in front of the history at offset ``at`` of row ``h`` (ebus_bcu.rows: its
    length, then the commands, newest first), keeping the newest ``keep`` (the slots after
    them 0.0, as the rows hold a history)."""
    n = int(h[at])
    new_n = min(n + 1, keep)
    if new_n > HISTORY_CAPACITY:
        raise ValueError("warning: more commands in transit than a history holds")
    for k in range(new_n - 1, 0, -1):
        h[at + 1 + k] = h[at + k]
    h[at + 1] = cmd
    for k in range(new_n, n):
        h[at + 1 + k] = 0.0
    h[at] = float(new_n)
