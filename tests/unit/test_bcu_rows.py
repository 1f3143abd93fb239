"""The BCU's rows (ebus_bcu/rows.py): every record survives its row exactly, and a command
history fits its slots for every parameter set BcuParams allows."""

from __future__ import annotations

import dataclasses
import math

import pytest

from ebus_bcu import records as R
from ebus_bcu import rows
from ebus_bcu.bcu import initial_state
from ebus_bcu.params import BcuParams, load_bcu_params
from ebus_bcu.pressure import commands_in_transit


def _round_trip(record):
    back = rows.from_row(type(record), rows.to_row(record))
    assert back == record
    assert repr(back) == repr(record)  # the fields' own types too (bool, int, float, str)
    return back


def test_every_state_and_verdict_record_survives_its_row() -> None:
    p = load_bcu_params()
    _round_trip(initial_state(p))
    _round_trip(R.Command((1.5, None, 2.0, None), (None, 1, None, -1), -300.0, 2))
    _round_trip(R.Supervision(True, False, True, "friction_only", -1200.0, 800.0))
    _round_trip(
        R.WarningState(
            sensors_ok_s=0.25,
            cycle_step=3,
            pressure_prev_pa=(1e5, 2e5, 0.0, 3.5e5),
            sent=((1, 0), (), (-1,), (0, 0, 0)),
            modulator_fault=(False, True, False, False),
        )
    )
    _round_trip(R.ValveState(-1, 0.03, (-1, 0, 1, 1)))
    health = R.SensorHealth(excluded=True, excluded_s=0.5, overspeed_cycles=3, since_deep_s=0.1)
    _round_trip(R.EstimatorState(sensors=(health,) * 4, initialised=True, mass_kg=15000.0))


def test_a_none_wheel_is_nan_and_an_unset_pressure_has_its_flag() -> None:
    row = rows.to_row(R.Command((None, 1.0, None, 2.0), (1, None, None, None), 0.0, 0))
    assert math.isnan(row[rows.CMD_TORQUE_TARGET]) and row[rows.CMD_TORQUE_TARGET + 1] == 1.0
    assert row[rows.CMD_VALVE_OVERRIDE] == 1.0 and math.isnan(row[rows.CMD_VALVE_OVERRIDE + 1])
    assert rows.to_row(R.WarningState())[rows.WS_PRESSURE_PREV] == 0.0


def test_the_nested_offsets_are_the_parts_own() -> None:
    s = dataclasses.replace(
        initial_state(load_bcu_params()),
        supervisor=R.SupervisorState(True, 0.5, True, 2),
        cycles=7,
    )
    row = rows.to_row(s)
    assert rows.BS_ESTIMATOR == 0  # the estimate stage's offsets are the state row's
    assert row[rows.BS_SUPERVISOR + rows.SV_ENTRIES] == 2.0
    assert row[rows.BS_SUPERVISOR + rows.SV_MCU_OK] == 0.5
    assert row[rows.BS_CYCLES] == 7.0
    assert len(row) == rows.STATE_SIZE


def test_a_history_fits_for_every_cycle_and_latency_the_parameters_allow() -> None:
    md = {f.name: f.metadata for f in dataclasses.fields(BcuParams)}
    worst = dataclasses.replace(
        load_bcu_params(),
        cycle_s=md["cycle_s"]["lo"],
        valve_latency_s=md["valve_latency_s"]["hi"],
    )
    # the warning stage keeps one more than the commands in transit
    assert commands_in_transit(worst) + 1 <= rows.HISTORY_CAPACITY
    with pytest.raises(ValueError, match="history"):
        rows.to_row(R.ValveState(1, 0.0, (1,) * (rows.HISTORY_CAPACITY + 1)))


def test_an_unknown_field_kind_is_named() -> None:
    @dataclasses.dataclass(frozen=True)
    class Odd:
        mapping: dict

    with pytest.raises(TypeError, match=r"Odd\.mapping"):
        rows.layout(Odd)


def test_the_parameters_view_holds_the_strategy_code() -> None:
    p = dataclasses.replace(load_bcu_params(), strategy="proposed_plus")
    view = rows.params_view(p, False)[0]
    assert view.strategy_code == 4 and view.valve_latency_s == p.valve_latency_s
    assert rows.params_view(p, True)[0]["strategy_code"] == 4
