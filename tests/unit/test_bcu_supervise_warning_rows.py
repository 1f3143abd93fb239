"""The BCU's supervision and warning stages on rows (stages/supervise.py, stages/warning.py): at
their offsets in a whole `BcuState` row they write their own part only, and a command history
they push stays a row's history (its slots after the newest commands 0.0)."""

from __future__ import annotations

import dataclasses

from ebus_bcu import records as R
from ebus_bcu import rows
from ebus_bcu.params import load_bcu_params
from ebus_bcu.pressure import commands_in_transit
from ebus_bcu.stages import estimate, supervise, warning
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

P = load_bcu_params()
PK = rows.params_view(P, False)[0]
INP = R.BcuInputs(
    t_s=0.1,
    wheel_speed_rad_s=(30.0, 30.0, 30.0, 30.0),
    chamber_pressure_pa=(1e5, 2e5, 0.0, 3e5),
    foot_valve_pressure_pa=2e5,
    accel_x_mps2=-1.0,
    yaw_rate_rad_s=0.0,
    vcu_demand_valid=True,
    regen_allowance_valid=True,
    regen_enable=True,
    regen_allowance_nm=900.0,
    mcu_valid=True,
    mcu_avail_regen_nm=1200.0,
    mcu_avail_drive_nm=800.0,
)
FILLER = -7.25  # what the other parts of the state row hold here


def _state_row(at: int, record) -> list[float]:
    y = [FILLER] * rows.STATE_SIZE
    rows.put(y, at, record)
    return y


def _outside(row: list[float], at: int, size: int) -> list[float]:
    return row[:at] + row[at + size :]


def test_supervise_row_writes_the_supervisor_part_only() -> None:
    at = rows.BS_SUPERVISOR
    x = _state_row(at, R.SupervisorState(fallback=True, mcu_ok_s=0.5, links_seen=True, entries=2))
    y, sup = list(x), [0.0] * rows.SUPERVISION_SIZE
    supervise.supervise_row(x, y, at, rows.to_row(INP), False, PK, sup)
    assert _outside(y, at, rows.SUPERVISOR_SIZE) == _outside(x, at, rows.SUPERVISOR_SIZE)
    assert rows.from_row(R.Supervision, sup).strategy == P.strategy  # the links are valid
    faulty = dataclasses.replace(INP, mcu_valid=False)
    supervise.supervise_row(x, y, at, rows.to_row(faulty), False, PK, sup)
    assert sup[rows.SUP_STRATEGY] == supervise.FALLBACK_CODE != supervise.NO_ABS_CODE


def test_warning_rows_write_the_warning_part_only() -> None:
    at = rows.BS_WARNING
    state = R.WarningState(pressure_prev_pa=(1e5, 2e5, 0.0, 3e5), sent=((0, 0), (1,), (), (-1,)))
    x = _state_row(at, state)
    y = list(x)
    assert warning.valve_cycle_row(y, at, False, PK) == warning.VALVE_CYCLE[0]
    est = [0.0] * estimate.ESTIMATE_SIZE
    verdict = [0.0] * warning.VERDICT_SIZE
    warning.update_row(y, at, rows.to_row(INP), est, [VALVE_HOLD] * 4, PK, verdict)
    assert _outside(y, at, rows.WARNING_SIZE) == _outside(x, at, rows.WARNING_SIZE)
    assert verdict[warning.WV_LAMP] == 1.0  # the self-check has not passed yet


def test_a_pushed_history_keeps_the_newest_commands_and_zero_slots_after() -> None:
    keep = commands_in_transit(P) + 1
    long = (VALVE_EXHAUST,) * (keep + 3)  # longer than the stage keeps (another parameter set)
    state = R.WarningState(sent=(long, (), (VALVE_INFLATE,) * keep, (VALVE_HOLD,)))
    y, verdict = rows.to_row(state), [0.0] * warning.VERDICT_SIZE
    cmds = [VALVE_INFLATE, VALVE_HOLD, VALVE_EXHAUST, VALVE_INFLATE]
    warning.update_row(y, 0, rows.to_row(INP), [0.0] * estimate.ESTIMATE_SIZE, cmds, PK, verdict)
    new = rows.from_row(R.WarningState, y)
    assert new.sent == tuple((cmds[i], *state.sent[i])[:keep] for i in range(R.N_WHEELS))
    assert rows.to_row(new) == y  # the slots past each history's length are 0.0 again


def test_valve_cycle_returns_the_state_itself_once_the_cycle_is_complete() -> None:
    done = R.WarningState(cycle_step=len(warning.VALVE_CYCLE))
    assert warning.valve_cycle(done, False, P) == (done, None)
    assert warning.valve_cycle(done, False, P)[0] is done
