"""A wheel whose speed sensor is excluded (issue 16, the stuck-sensor cells of the fault matrix):
the BCU's actuation brakes it from its axle partner's low-passed torque, first released, then
close to the partner with a yaw-rate correction, and dithers its valve so that the pressure is
right on average; proposed_plus gives up its motor share while a rear sensor is excluded; the
learnt bias of the phase-plane target does not wind up while the brakes cannot follow.

Pure-law tests on the BCU's own records, no plant."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ebus_bcu.laws.phase_plane_abs import phase_plane_wheels
from ebus_bcu.params import load_bcu_params
from ebus_bcu.pressure import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE
from ebus_bcu.records import ControlMemory, SensorHealth, ValveState
from ebus_bcu.stages.actuate import dithered_valve, unseen_wheel_torque_nm
from ebus_bcu.strategies.proposed_plus import motor_share_nm
from helpers.bcu_records import REAR_ABS, check_sensor, estimate, memory, supervision

P = load_bcu_params(overrides={"strategy": "proposed"})
PARTNER_NM = 3000.0
FL, FR, RL, RR = range(4)


def test_sensor_health_counts_the_time_since_the_exclusion() -> None:
    h = SensorHealth()
    assert h.excluded_s == 0.0
    h = check_sensor(h, 10.0, float("nan"), 5.0, 5.0, 0.0, P)  # a NaN reading excludes
    assert h.excluded and h.excluded_s == 0.0
    for _ in range(7):
        h = check_sensor(h, 10.0, 10.0, 5.0, 5.0, 0.0, P)
    assert h.excluded_s == pytest.approx(7 * P.cycle_s)


def test_first_released_then_close_to_the_partner() -> None:
    early = unseen_wheel_torque_nm(FL, PARTNER_NM, 0.5 * P.sensor_fault_release_s, 0.0, P)
    assert early == pytest.approx(P.sensor_fault_release_ratio * PARTNER_NM)
    late = unseen_wheel_torque_nm(FL, PARTNER_NM, P.sensor_fault_release_s, 0.0, P)
    assert late == pytest.approx(P.sensor_fault_pressure_ratio * PARTNER_NM)
    assert late > early


@pytest.mark.parametrize(("wheel", "turning_away"), [(FL, -1.0), (RL, -1.0), (FR, 1.0), (RR, 1.0)])
def test_the_yaw_rate_correction_brakes_the_side_that_stops_the_turn(wheel, turning_away) -> None:
    """A left wheel braked less turns the bus right (negative yaw rate): it gets more, and less
    when the bus turns the other way; mirrored on the right."""
    t = P.sensor_fault_release_s + 1.0
    base = unseen_wheel_torque_nm(wheel, PARTNER_NM, t, 0.0, P)
    small = 0.2 * PARTNER_NM / P.sensor_fault_yaw_gain_nm_s * 0.5  # within the ratios' range
    more = unseen_wheel_torque_nm(wheel, PARTNER_NM, t, turning_away * small, P)
    less = unseen_wheel_torque_nm(wheel, PARTNER_NM, t, -turning_away * small, P)
    assert more == pytest.approx(base + P.sensor_fault_yaw_gain_nm_s * small)
    assert less == pytest.approx(base - P.sensor_fault_yaw_gain_nm_s * small)


def test_the_correction_stays_within_the_release_and_the_max_ratio() -> None:
    t = P.sensor_fault_release_s + 1.0
    hi = unseen_wheel_torque_nm(FL, PARTNER_NM, t, -10.0, P)
    lo = unseen_wheel_torque_nm(FL, PARTNER_NM, t, 10.0, P)
    assert hi == pytest.approx(P.sensor_fault_max_ratio * PARTNER_NM)
    assert lo == pytest.approx(P.sensor_fault_release_ratio * PARTNER_NM)


def test_the_valve_dithers_a_pressure_error_no_single_pulse_would_reduce() -> None:
    """A chamber held 8 kPa below its target (one pulse would overshoot it by more): the
    integrated error fires an inflate pulse after sensor_fault_dither_s x deadband / 8 kPa,
    then starts again from zero; above the target it exhausts."""
    threshold = P.pressure_deadband_pa * P.sensor_fault_dither_s
    vs, error, cmds = ValveState(VALVE_HOLD, 1.0, (VALVE_HOLD,)), 0.0, []
    for _ in range(20):
        error += 8e3 * P.cycle_s
        vs, error = dithered_valve(vs, error, P)
        cmds.append(vs.cmd)
    first = cmds.index(VALVE_INFLATE)
    assert first == int(threshold / (8e3 * P.cycle_s))  # the cycle the integral passes it
    assert all(c == VALVE_HOLD for c in cmds[:first])
    vs, error = ValveState(VALVE_HOLD, 1.0, (VALVE_HOLD,)), 0.0
    vs, error = dithered_valve(vs, -threshold - 1.0, P)
    assert vs.cmd == VALVE_EXHAUST and error == 0.0
    vs, error = dithered_valve(vs, 0.5 * threshold, P)
    assert error == 0.5 * threshold  # below the threshold: kept, nothing fired


def test_proposed_plus_gives_up_its_share_with_a_rear_sensor_excluded() -> None:
    p = load_bcu_params(overrides={"strategy": "proposed_plus"})
    sup, mem = supervision(-2500.0), memory(4000.0, 4000.0)
    healthy = motor_share_nm(REAR_ABS, estimate(), sup, mem, p)
    assert healthy == pytest.approx(4000.0)
    for wheel in (RL, RR):
        excluded = tuple(i == wheel for i in range(4))
        e = replace(estimate(t_dyna=(0.0, 0.0, 300.0, 300.0)), excluded=excluded)
        assert motor_share_nm(REAR_ABS, e, sup, mem, p) == pytest.approx(300.0)
        e = replace(e, t_dyna_nm=(0.0, 0.0, -300.0, -300.0))
        assert motor_share_nm(REAR_ABS, e, sup, mem, p) == 0.0  # never drives


def test_the_learnt_bias_does_not_wind_up_while_the_brakes_cannot_follow() -> None:
    """T_dyna far below the steady torque (deep slip): the target is below zero, so the bias
    holds; with a target inside the brakes' range it integrates."""
    p = load_bcu_params(overrides={"strategy": "proposed_plus"})
    active = ControlMemory(abs_active=(True,) * 4, t_steady_filt_nm=(5000.0,) * 4)
    e = replace(estimate(t_dyna=(-8000.0,) * 4), t_steady_nm=(5000.0,) * 4)
    m = active
    for _ in range(50):
        m = phase_plane_wheels(range(4), e, m, True, p)
    assert m.dyna_bias_nm == (0.0,) * 4  # 5000 - 8000 < 0: held from the first cycle
    e = replace(e, t_dyna_nm=(-1000.0,) * 4)
    m = phase_plane_wheels(range(4), e, active, True, p)
    assert all(b < 0.0 for b in m.dyna_bias_nm)  # 5000 - 1000 > 0: it learns
