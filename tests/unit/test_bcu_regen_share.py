"""proposed_plus's allocation (issue 13): the motor carries the rear steady torque within the
capacity the MCU reports, takes releases first, never drives; the valves take the rest.

Pure-law tests on the BCU's own records (Estimate, Supervision, ControlMemory), no plant."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ebus_bcu.laws.common import rear_wheel_torque_nm
from ebus_bcu.params import load_bcu_params
from ebus_bcu.records import BcuInputs
from ebus_bcu.strategies.proposed_plus import ProposedPlus, motor_share_nm
from helpers.bcu_records import REAR_ABS, estimate, memory, supervision

P = load_bcu_params(overrides={"strategy": "proposed_plus"})


def capacity(shaft_min_nm: float) -> float:
    return rear_wheel_torque_nm(shaft_min_nm, P)


def test_capacity_binds_the_share() -> None:
    # 1000 N m of shaft regen = 3100 N m at each rear wheel, below the 7000 N m steady torque
    m = motor_share_nm(REAR_ABS, estimate(), supervision(-1000.0), memory(7000.0, 7200.0), P)
    assert m == pytest.approx(capacity(-1000.0)) and m == pytest.approx(3100.0)


def test_share_is_the_lower_rear_steady_torque_plus_the_release() -> None:
    est = estimate(t_dyna=(0.0, 0.0, -200.0, -400.0))
    m = motor_share_nm(REAR_ABS, est, supervision(-2500.0), memory(1500.0, 6000.0), P)
    assert m == pytest.approx(1500.0 - 300.0)  # min steady (split: the low wheel) + mean T_dyna


def test_a_re_apply_goes_to_the_valves() -> None:
    """T_dyna > 0 (re-apply after a release) is not added to the motor's share: the valves
    build it (a motor re-applying as fast as it releases limit-cycled on snow)."""
    est = estimate(t_dyna=(0.0, 0.0, 200.0, 400.0))
    m = motor_share_nm(REAR_ABS, est, supervision(-2500.0), memory(1500.0, 6000.0), P)
    assert m == pytest.approx(1500.0)


def test_the_steady_share_is_clipped_to_the_capacity() -> None:
    est = estimate(t_dyna=(0.0, 0.0, 5000.0, 5000.0))
    m = motor_share_nm(REAR_ABS, est, supervision(-1000.0), memory(4000.0, 4000.0), P)
    assert m == pytest.approx(3100.0)


def test_a_release_goes_to_the_motor_first_and_never_drives() -> None:
    sup, mem = supervision(-1000.0), memory(7000.0, 7000.0)
    partial = motor_share_nm(REAR_ABS, estimate(t_dyna=(0, 0, -1000.0, -1000.0)), sup, mem, P)
    assert partial == pytest.approx(3100.0 - 1000.0)
    full = motor_share_nm(REAR_ABS, estimate(t_dyna=(0, 0, -9000.0, -9000.0)), sup, mem, P)
    assert full == 0.0  # not negative: no drive torque


def test_no_regen_allowed_means_no_motor_share() -> None:
    m = motor_share_nm(REAR_ABS, estimate(), supervision(0.0), memory(7000.0, 7000.0), P)
    assert m == 0.0


def inputs() -> BcuInputs:
    """Braking hard at 30 km/h, every link valid, the MCU offering 1000 N m of shaft regen."""
    links = {"vcu_demand_valid": True, "regen_allowance_valid": True, "mcu_valid": True}
    vcu = {"pedal_travel": 1.0, "demand_decel_mps2": 8.0, "vehicle_mode": 1, "regen_enable": True}
    mcu = {"regen_allowance_nm": 2500.0, "mcu_avail_regen_nm": 1000.0, "mcu_avail_drive_nm": 500.0}
    wheels = (19.0, 19.0, 18.0, 18.0)
    pressures = (400e3, 400e3, 300e3, 300e3)
    return BcuInputs(1.0, wheels, pressures, 800e3, -5.0, 0.0, **links, **vcu, **mcu)


def test_the_valves_take_what_the_motor_does_not() -> None:
    """Through the strategy's command: rear pneumatic target = T_opt - the motor's wheel torque,
    the shaft request is the share (regen negative), the front stays pneumatic."""
    est = replace(estimate(t_dyna=(0.0, 0.0, -300.0, 100.0)), slip=(0.1, 0.1, 0.2, 0.2))
    mem = memory(7000.0, 7500.0)
    sup = supervision(-1000.0)
    mem2, cmd = ProposedPlus().command(est, sup, inputs(), mem, P)
    assert mem2.abs_active[2] and mem2.abs_active[3]
    wheel = rear_wheel_torque_nm(cmd.motor_request_nm, P)
    assert cmd.motor_request_nm < 0.0
    for i in (2, 3):
        t_opt = mem2.t_steady_filt_nm[i] + mem2.dyna_bias_nm[i] + est.t_dyna_nm[i]
        assert cmd.torque_target_nm[i] == pytest.approx(t_opt - wheel)
        assert cmd.torque_target_nm[i] > 0.0
    # the share of the cycle's updated memory: min rear steady + mean T_dyna (-100, a release)
    assert wheel == pytest.approx(motor_share_nm(REAR_ABS, est, sup, mem2, P))
