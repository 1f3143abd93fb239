"""The strategy registry and the strategy interface of the BCU step (ebus_bcu.strategies)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from dataclasses import replace

import pytest

from ebus_bcu import params as bcu_params
from ebus_bcu import rows, strategies
from ebus_bcu.bcu import initial_state, step
from ebus_bcu.laws.common import rear_wheel_torque_nm, shaft_torque_nm
from ebus_bcu.params import load_bcu_params
from ebus_bcu.records import REQUEST_ABS, BcuInputs, Command, ControlMemory, Estimate, Supervision
from ebus_bcu.strategies.base import Strategy
from ebus_msgs_py import kernels
from ebus_msgs_py.can import load_database
from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_INFLATE

P = load_bcu_params()


def inputs(t_s: float, mcu_valid: bool = True) -> BcuInputs:
    """Rolling at 10 m/s, driver braking at 4 bar, every link valid (unless ``mcu_valid``)."""
    w = 10.0 / P.wheel_radius_m
    return BcuInputs(
        t_s=t_s,
        wheel_speed_rad_s=(w, w, w, w),
        chamber_pressure_pa=(2e5, 2e5, 2e5, 2e5),
        foot_valve_pressure_pa=4e5,
        accel_x_mps2=-3.0,
        yaw_rate_rad_s=0.0,
        pedal_travel=0.5,
        demand_decel_mps2=3.0,
        vehicle_mode=1,
        vcu_demand_valid=True,
        regen_allowance_nm=1000.0,
        regen_enable=True,
        regen_allowance_valid=True,
        mcu_avail_regen_nm=1000.0,
        mcu_avail_drive_nm=500.0,
        mcu_valid=mcu_valid,
    )


def test_names_are_the_dbc_value_table_and_the_parameter_choices() -> None:
    for frame in ("BCU_MotorTorqueRequest", "BCU_Status"):
        choices = load_database().get_message_by_name(frame).get_signal_by_name("Strategy").choices
        assert {str(v): k for k, v in choices.items()} == strategies.STRATEGY_CODE
    choices = {f.name: f for f in dataclasses.fields(bcu_params.BcuParams)}["strategy"].metadata
    assert tuple(choices["choices"]) == strategies.STRATEGIES


def test_every_unit_implements_the_interface_under_its_name() -> None:
    assert len(strategies.STRATEGIES) == len(set(strategies.STRATEGIES)) == 5
    for name, unit in strategies.REGISTRY.items():
        assert isinstance(unit, Strategy)
        assert unit.name == name
        assert strategies.get(name) is unit
    with pytest.raises(ValueError, match=r"unknown strategy 'abs9'.*proposed"):
        strategies.get("abs9")


def test_the_registry_does_not_import_the_parameter_loader() -> None:
    """So params.py can take STRATEGIES from the registry without an import cycle."""
    code = "import sys, ebus_bcu.strategies; assert 'ebus_bcu.params' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_one_sign_convention_between_shaft_and_rear_wheel() -> None:
    # regenerative (negative) shaft torque brakes the rear wheels (positive)
    assert rear_wheel_torque_nm(-100.0, P) == pytest.approx(100.0 * P.driveline_ratio / 2.0)
    assert shaft_torque_nm(rear_wheel_torque_nm(-123.0, P), P) == pytest.approx(-123.0)


def exhaust_and_regen_row(y, at, est, sup, u, p, cmd) -> None:
    """A stand-in strategy's row code: vent every chamber, ask for 100 N m of regen."""
    for i in range(4):
        cmd[rows.CMD_TORQUE_TARGET + i] = rows.NONE
        cmd[rows.CMD_VALVE_OVERRIDE + i] = float(VALVE_EXHAUST)
    cmd[rows.CMD_MOTOR_REQUEST] = -100.0
    cmd[rows.CMD_REQUEST_MODE] = float(REQUEST_ABS)


def test_step_runs_the_strategy_of_its_code_and_falls_back_on_a_fault(monkeypatch) -> None:
    # the step dispatches on the strategy's DBC code (strategy_row): interpreted, the unit's row
    # function is looked up by name, so a stand-in takes its place
    monkeypatch.setenv(kernels.ENV_SWITCH, "0")
    monkeypatch.setattr(strategies, "proposed_row", exhaust_and_regen_row)
    p = replace(P, strategy="proposed")
    s = initial_state(p)
    for k in range(3):
        s, o = step(s, inputs(k * p.cycle_s), p)
    assert o.strategy == "proposed"
    assert o.valve_cmd == (VALVE_EXHAUST,) * 4
    assert o.motor_torque_request_nm == -100.0
    assert o.request_mode == REQUEST_ABS
    # MCU status lost: friction_only (the real unit) and no motor request in the same cycle
    s, o = step(s, inputs(3 * p.cycle_s, mcu_valid=False), p)
    assert (o.strategy, o.fallback_active, o.fault_mcu) == ("friction_only", True, True)
    assert o.motor_torque_request_nm == 0.0
    assert o.valve_cmd != (VALVE_EXHAUST,) * 4


def test_every_code_reaches_its_own_unit() -> None:
    est = rows.to_row(_estimate())
    for name, code in strategies.STRATEGY_CODE.items():
        sup = rows.to_row(Supervision(False, False, False, name, -1000.0, 500.0))
        y, cmd = rows.to_row(ControlMemory()), [0.0] * rows.COMMAND_SIZE
        strategies.strategy_row(code, y, 0, est, sup, rows.to_row(inputs(0.0)), P, cmd)
        memory, command = strategies.get(name).command(
            _estimate(), rows.from_row(Supervision, sup), inputs(0.0), ControlMemory(), P
        )
        assert rows.from_row(ControlMemory, y) == memory, name
        assert rows.from_row(Command, cmd) == command, name
    with pytest.raises(ValueError, match="unknown strategy code"):
        strategies.strategy_row(len(strategies.STRATEGIES), y, 0, est, sup, [], P, cmd)


def _estimate() -> Estimate:
    """A braking bus at 10 m/s, the rear wheels deep in slip (every unit acts)."""
    f4 = (0.0,) * 4
    return Estimate(
        v_ref_mps=10.0,
        accel_x_mps2=-6.0,
        mass_kg=15000.0,
        excluded=(False,) * 4,
        axle_dead=(False,) * 4,
        slip=(0.05, 0.05, 0.3, 0.3),
        wheel_accel_mps2=(-6.0, -6.0, -20.0, -20.0),
        t_steady_nm=(8000.0,) * 4,
        t_dyna_nm=(100.0, 100.0, -900.0, -900.0),
        demand_nm=(12000.0,) * 4,
        pneumatic_nm=(9000.0,) * 4,
        foot_valve_pressure_pa=6e5,
        braking=True,
        abs_allowed=True,
        excluded_s=f4,
    )


def test_no_abs_passes_the_driver_pressure_through() -> None:
    p = replace(P, strategy="no_abs")
    s = initial_state(p)
    for k in range(3):
        s, o = step(s, inputs(k * p.cycle_s), p)
    assert o.valve_cmd == (VALVE_INFLATE,) * 4
    assert o.motor_torque_request_nm == 0.0
    assert not any(o.abs_active)
