"""The plant's subsystem formulas one at a time, against closed forms and finite differences."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from ebus_plant import battery, body, cycle, driveline, motor, pneumatics, tyre
from ebus_plant.params import PlantParams, default_params_path, load_plant_params
from ebus_plant.plant import plant_consts
from ebus_plant.road import SURFACES, surface

DT = 0.001


@pytest.fixture(scope="module")
def p() -> PlantParams:
    return load_plant_params(default_params_path("laden"))


# --- constants


def test_constants_are_built_once_per_parameter_set(p: PlantParams) -> None:
    assert plant_consts(p) is plant_consts(p)
    other = load_plant_params(default_params_path("laden"))  # equal values, another object
    assert plant_consts(other) is not plant_consts(p)
    assert plant_consts(other).params is other


def test_params_does_not_import_the_plant() -> None:
    code = "import sys, ebus_plant.params; print('ebus_plant.plant' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --- pneumatics


def test_flow_function_is_continuous_at_the_critical_ratio(p: PlantParams) -> None:
    k = plant_consts(p).pneumatic
    crit = k.critical_pressure_ratio
    g = p.brake_air_heat_capacity_ratio
    np.testing.assert_allclose(crit, (2 / (g + 1)) ** (g / (g - 1)), rtol=1e-15)
    below = pneumatics.flow_function_s_per_m(crit, k)
    above = pneumatics.flow_function_s_per_m(crit * (1 + 1e-9), k)
    np.testing.assert_allclose(above, below, rtol=1e-6)
    assert pneumatics.flow_function_s_per_m(1.0, k) == 0.0


def test_orifice_mass_flow_matches_the_textbook_form(p: PlantParams) -> None:
    k = plant_consts(p).pneumatic
    g = p.brake_air_heat_capacity_ratio
    rt = p.brake_air_gas_constant_j_kg_k * p.brake_air_temperature_k
    area = 2e-5
    for pr in (0.6, 0.8, 0.95):
        up = 9e5
        textbook = (
            area * up * math.sqrt(2 * g / ((g - 1) * rt) * (pr ** (2 / g) - pr ** ((g + 1) / g)))
        )
        flow = pneumatics.orifice_mass_flow_kg_s(area, up, pr * up, k)
        np.testing.assert_allclose(flow, textbook, rtol=1e-12)
    assert pneumatics.orifice_mass_flow_kg_s(area, 5e5, 6e5, k) == 0.0


def chamber_pa(chamber_pa: float, valve_cmd: int, line_pa: float, dt_s: float, k) -> float:
    """Chamber gauge pressure after dt_s of ``pneumatics.modulator_chamber``, air at T_s."""
    return pneumatics.modulator_chamber(
        chamber_pa, k.supply_temperature_k, valve_cmd, line_pa, dt_s, k
    )[0]


@pytest.mark.parametrize("valve_cmd", [1, -1])
def test_chamber_moves_toward_its_source_and_never_past_it(p: PlantParams, valve_cmd: int) -> None:
    k = plant_consts(p).pneumatic
    line = 8e5
    source = line if valve_cmd == 1 else 0.0
    pc = 4e5
    for _ in range(5000):
        new = chamber_pa(pc, valve_cmd, line, DT, k)
        assert abs(new - source) <= abs(pc - source)
        pc = new
    np.testing.assert_allclose(pc, source, atol=1e-3 * line)


def test_modulator_hold_keeps_and_bad_command_raises(p: PlantParams) -> None:
    k = plant_consts(p).pneumatic
    assert chamber_pa(3e5, 0, 8e5, DT, k) == pytest.approx(3e5, abs=1e-9)
    assert chamber_pa(3e5, 1, 8e5, DT, k) > 3e5
    assert chamber_pa(3e5, -1, 8e5, DT, k) < 3e5
    with pytest.raises(ValueError, match="valve_cmd"):
        chamber_pa(3e5, 2, 8e5, DT, k)
    with pytest.raises(ValueError, match=r"valve_cmd \(1, 1, 3, 1\)"):
        pneumatics.brake_circuit((0.0,) * 4, (293.15,) * 4, (1, 1, 3, 1), 8e5, DT, k)
    with pytest.raises(ValueError, match=r"valve_cmd \(1, 1, 3, 1\)"):
        pneumatics.check_valve_cmd((1, 1, 3, 1))
    pneumatics.check_valve_cmd((1, 0, -1, 1))


def test_solenoid_armature_follows_its_coil_after_the_delay() -> None:
    on, pending = False, 0.0
    trace = []
    for k in range(60):
        on, pending = pneumatics.solenoid_armature(on, k < 40, pending, DT, 0.030, 0.010)
        trace.append(on)
    assert trace.index(True) == 30 and trace[30:40] == [True] * 10
    assert trace[40:50] == [True] * 10 and trace[50:] == [False] * 10  # drop-out 10 ms
    # a coil back before the delay elapsed resets the count: the armature never moves
    on, pending = False, 0.0
    for k in range(100):
        on, pending = pneumatics.solenoid_armature(on, (k % 40) < 29, pending, DT, 0.030, 0.010)
        assert not on


def test_reservoir_compressor_hysteresis(p: PlantParams) -> None:
    k = plant_consts(p).pneumatic
    cut_in, cut_out = k.compressor_cut_in_pressure_pa, k.compressor_cut_out_pressure_pa
    res, on = pneumatics.reservoir(cut_in + 1.0, False, 0.0, DT, k)
    assert not on  # above cut-in: stays off
    res, on = pneumatics.reservoir(cut_in + 1.0, False, 1e-3, DT, k)
    assert on and res == pytest.approx(cut_in + 1.0 - k.reservoir_pa_per_kg * 1e-3)
    res2, on = pneumatics.reservoir(res, True, 0.0, DT, k)
    assert on and res2 - res == pytest.approx(
        k.reservoir_pa_per_kg * k.compressor_mass_flow_kg_s * DT
    )
    res3, on = pneumatics.reservoir(cut_out - 1.0, True, 0.0, DT, k)
    assert not on and res3 == cut_out  # stops at cut-out


def test_the_delay_lines_delay_by_whole_steps(p: PlantParams) -> None:
    """The foot-valve line's dead time and the hose's delay (cycle.delay_lines, the shift
    registers at the end of the cycle's state): what goes in comes out n steps later."""
    k = plant_consts(p).pneumatic
    n_line = pneumatics.delay_steps(k.line_dead_time_s, DT)
    n_hose = pneumatics.delay_steps(k.modulator_line_delay_s, DT)
    assert n_line > 1 and n_hose > 1
    y = [0.0] * cycle.FIXED_SIZE + [-1.0] * n_line + [1] * (4 * n_hose)
    supplies, commands = [], []
    valves = [(i % 3 - 1, 1, 0, -1) for i in range(3 * n_line)]
    for i, v in enumerate(valves):
        supply, cmd = cycle.delay_lines(y, v, float(i), n_line, n_hose)
        supplies.append(supply)
        commands.append(cmd)
    assert supplies[:n_line] == [-1.0] * n_line  # what the line held
    assert supplies[n_line:] == [float(i) for i in range(2 * n_line)]
    assert commands[:n_hose] == [(1, 1, 1, 1)] * n_hose
    assert commands[n_hose:] == valves[: len(valves) - n_hose]
    assert cycle.delay_lines(y, (0, 0, 0, 0), 7.0, 0, 0) == (7.0, (0, 0, 0, 0))  # no delay


def test_brake_torque_is_linear_above_the_threshold(p: PlantParams) -> None:
    k = plant_consts(p).pneumatic
    thr = k.threshold_pressure_pa
    assert pneumatics.brake_torque_nm(2.0, thr, k) == 0.0
    assert pneumatics.brake_torque_nm(2.0, thr + 1e5, k) == pytest.approx(2e5)


# --- battery


def test_ocv_interpolates_the_table(p: PlantParams) -> None:
    t = p.battery_ocv_table_v
    for i in range(11):
        assert battery.open_circuit_voltage_v(i / 10, t) == pytest.approx(t[i], rel=1e-12)
    assert battery.open_circuit_voltage_v(0.25, t) == pytest.approx(0.5 * (t[2] + t[3]))
    assert battery.open_circuit_voltage_v(1.5, t) == pytest.approx(t[10], rel=1e-15)
    assert battery.open_circuit_voltage_v(-0.5, t) == t[0]


def test_battery_step_closes_the_power_balance(p: PlantParams) -> None:
    k = plant_consts(p).battery
    ocv = battery.open_circuit_voltage_v(0.6, k.ocv_table_v)
    p_chg, p_dis = battery.power_limits_w(ocv, 0.6, k)
    assert battery.power_limits_w(ocv, 1.0, k)[0] == 0.0
    assert battery.power_limits_w(ocv, 0.0, k)[1] == 0.0
    for power in (-0.5 * p_chg, 0.5 * p_dis):
        soc, volt, cur = battery.battery_step(0.6, ocv, power, p_chg, p_dis, DT, k)
        np.testing.assert_allclose(volt * cur, power, rtol=1e-12)
        np.testing.assert_allclose(volt, ocv - k.internal_resistance_ohm * cur, rtol=1e-15)
        assert (soc < 0.6) == (power > 0.0)
    _, volt, cur = battery.battery_step(0.6, ocv, -10 * p_chg, p_chg, p_dis, DT, k)
    np.testing.assert_allclose(volt * cur, -p_chg, rtol=1e-12)  # clipped to the charge limit


# --- motor


def test_torque_envelope_base_speed_power_and_fade(p: PlantParams) -> None:
    k = plant_consts(p).motor
    big = 1e9  # battery limits out of the way
    base = k.max_power_w / k.max_torque_nm
    assert motor.torque_limits_nm(0.5 * base, big, big, k)[1] == k.max_torque_nm
    np.testing.assert_allclose(
        motor.torque_limits_nm(2 * base, big, big, k)[1], k.max_power_w / (2 * base)
    )
    w0, w1 = k.regen_fade_zero_speed_rad_s, k.regen_fade_full_speed_rad_s
    assert motor.torque_limits_nm(w0, big, big, k)[0] == 0.0
    assert motor.torque_limits_nm(0.5 * (w0 + w1), big, big, k)[0] == pytest.approx(
        0.5 * k.max_torque_nm
    )
    # battery-bound: the limit torque's terminal power (through the map) is the battery's limit
    for w in (70.0, 100.0, 300.0):
        regen, drive = motor.torque_limits_nm(w, 1e4, 2e4, k)
        assert regen * w * motor.efficiency(regen, w, k) == pytest.approx(1e4, rel=1e-12)
        assert drive * w / motor.efficiency(drive, w, k) == pytest.approx(2e4, rel=1e-9)


def eta_closed_form(t_nm: float, w_rad_s: float, p: PlantParams) -> float:
    """1 / eta = 1 + rho_0 + rho_s w_s / (|w| + w_s) + beta (|T| / T_max - tau_o)^2."""
    rho = (
        p.motor_efficiency_loss_ratio_min
        + p.motor_efficiency_loss_ratio_low_speed
        * p.motor_efficiency_low_speed_rad_s
        / (abs(w_rad_s) + p.motor_efficiency_low_speed_rad_s)
        + p.motor_efficiency_loss_ratio_torque
        * (abs(t_nm) / p.motor_max_torque_nm - p.motor_efficiency_best_torque_fraction) ** 2
    )
    return 1.0 / (1.0 + rho)


def test_efficiency_map_closed_form_both_directions(p: PlantParams) -> None:
    k = plant_consts(p).motor
    for t, w in [(1250.0, 150.0), (2500.0, 100.0), (300.0, 20.0), (600.0, 400.0), (2500.0, 30.0)]:
        eta = eta_closed_form(t, w, p)
        assert motor.efficiency(t, w, k) == pytest.approx(eta, rel=1e-12)
        assert motor.efficiency(-t, w, k) == motor.efficiency(t, -w, k) == motor.efficiency(t, w, k)
        # motoring: electrical = mech / eta; generating: electrical = mech * eta
        assert motor.electrical_power_w(t * w, t, w, k) == pytest.approx(t * w / eta, rel=1e-12)
        assert motor.electrical_power_w(-t * w, -t, w, k) == pytest.approx(-t * w * eta, rel=1e-12)
    # the shipped map within the sourced bands: 94-96 % peak, 85-90 % at low speed and torque
    grid = [motor.efficiency(t, w, k) for t in np.linspace(0, 2500, 26) for w in range(1, 421)]
    assert 0.94 <= max(grid) <= 0.96
    assert 0.85 <= motor.efficiency(250.0, 10.0, k) <= 0.90


def test_shaft_torque_lags_then_stays_in_the_envelope(p: PlantParams) -> None:
    k = plant_consts(p).motor
    a = DT / k.torque_time_constant_s
    assert motor.shaft_torque_nm(0.0, 100.0, 50.0, 500.0, 500.0, DT, k) == pytest.approx(100.0 * a)
    # regen (200 N m here) opposes the rotation: negative torque forward, positive backward
    assert motor.shaft_torque_nm(-199.9, -1e4, 50.0, 200.0, 500.0, 1.0, k) == -200.0
    assert motor.shaft_torque_nm(199.9, 1e4, -50.0, 200.0, 500.0, 1.0, k) == 200.0
    # near standstill the rotor rings on the half-shafts: a drive torque held at a slow
    # backward swing is not chopped
    assert motor.shaft_torque_nm(300.0, 300.0, -1.0, 0.0, 500.0, DT, k) == 300.0


# --- tyre


def test_slip_ratio_braking_lock_and_standstill() -> None:
    assert tyre.slip_ratio(10.0, 10.0, 0.1) == (0.0, 10.0)
    assert tyre.slip_ratio(10.0, 0.0, 0.1)[0] == 1.0
    assert tyre.slip_ratio(10.0, 8.0, 0.1)[0] == pytest.approx(0.2)
    lam, den = tyre.slip_ratio(0.0, 0.0, 0.1)  # standstill: no 0 / 0
    assert (lam, den) == (0.0, 0.1)
    assert -1.0 <= tyre.slip_ratio(0.01, 5.0, 0.1)[0] <= 1.0  # spinning up: bounded


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_burckhardt_mu_equals_the_road_surface_and_its_slope(name: str) -> None:
    sf = surface(name)
    for s in (0.01, 0.05, 0.1, 0.3, 0.9):
        mu, dmu = tyre.burckhardt_mu(s, sf.burckhardt)
        np.testing.assert_allclose(mu, sf.mu(s), rtol=1e-12)
        h = 1e-7
        slope = (sf.mu(s + h) - sf.mu(s - h)) / (2 * h)
        np.testing.assert_allclose(dmu, max(slope, 0.0), rtol=1e-5, atol=1e-6)
    assert tyre.burckhardt_mu(1.5, sf.burckhardt) == (sf.mu_locked, 0.0)


def test_tyre_force_pure_slip_and_its_linearisation(p: PlantParams) -> None:
    # no relaxation: the slip is kinematic and the linearisation is the exact derivative
    k = dataclasses.replace(plant_consts(p).tyre, relaxation_length_m=0.0)
    coeffs = surface("wet_asphalt").burckhardt
    r = k.radius_m
    v, fz = 12.0, 3e4

    def fx(omega: float, vx: float) -> float:
        return tyre.tyre_forces(vx, 0.0, omega, 0.0, fz, 0.5, coeffs, DT, k)[0]

    omega = 0.95 * v / r
    fxb, fy, dmp, kv, (lam, gain, den) = tyre.tyre_forces(
        v, 0.0, omega, 0.0, fz, 0.5, coeffs, DT, k
    )
    np.testing.assert_allclose(fxb, surface("wet_asphalt").mu(lam) * fz, rtol=1e-12)
    assert fy == 0.0 and gain == 1.0 and den == v
    h = 1e-6
    np.testing.assert_allclose(dmp, r * (fx(omega - h, v) - fx(omega + h, v)) / (2 * h), rtol=1e-5)
    np.testing.assert_allclose(kv, (fx(omega, v + h) - fx(omega, v - h)) / (2 * h), rtol=1e-5)


def test_combined_slip_stays_within_the_friction_circle(p: PlantParams) -> None:
    k = plant_consts(p).tyre
    sf = surface("dry_asphalt")
    fz = 3e4
    for lam_target in (0.0, 0.05, 0.2, 1.0):
        for v_lat in (0.0, 0.3, 1.0, 4.0):
            omega = (1.0 - lam_target) * 10.0 / k.radius_m
            fxb, fy, *_ = tyre.tyre_forces(
                10.0, v_lat, omega, lam_target, fz, 0.5, sf.burckhardt, DT, k
            )
            assert math.hypot(fxb, fy) <= sf.mu_peak * fz * (1 + 1e-12)


# --- body and wheels


def test_steering_follows_within_rate_and_angle_limits(p: PlantParams) -> None:
    k = plant_consts(p).body
    step_max = k.steer_rate_max_rad_s * DT
    assert body.steering_angle_rad(0.0, 1.0, DT, k) == pytest.approx(step_max)
    a = 0.0
    for _ in range(100000):
        a = body.steering_angle_rad(a, 10.0, DT, k)
    assert a == pytest.approx(k.steer_max_rad)


def test_load_transfer_keeps_the_total_load(p: PlantParams) -> None:
    k = plant_consts(p).body
    static = sum(k.static_load_n)
    np.testing.assert_allclose(static, p.vehicle_mass_kg * p.vehicle_gravity_mps2, rtol=1e-12)
    fz = body.normal_loads_n(-5.0, 1.0, k)
    np.testing.assert_allclose(sum(fz), static, rtol=1e-12)
    braking = body.normal_loads_n(-5.0, 0.0, k)
    assert braking[0] > k.static_load_n[0] and braking[2] < k.static_load_n[2]  # onto the front
    left_turn = body.normal_loads_n(0.0, 2.0, k)  # accel_y > 0: turning left loads the right
    assert left_turn[1] > left_turn[0] and left_turn[3] > left_turn[2]


def test_a_stopped_wheel_with_its_brake_on_stays_stopped(p: PlantParams) -> None:
    k = plant_consts(p).body
    n, tb = body.free_wheel_spin(0.0, 10.0, 0.0, 500.0, 1e4, DT, k)
    assert n == 0.0 and tb == pytest.approx(k.wheel_radius_m * 500.0)
    dk = plant_consts(p).driveline
    # a pre-twisted axle held by its brakes: the wheels stay, the brakes take the shaft torque
    twist = (0.02, 0.02)
    nc, tw, n2, n3, tb2, tb3, ts = driveline.driven_axle_spin(
        0.0, twist, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e4, 1e4, 0.0, DT, dk
    )
    assert (n2, n3) == (0.0, 0.0) and tb2 == tb3 == pytest.approx(ts)
    assert ts == pytest.approx(dk.shaft_stiffness_nm_per_rad * 0.02, rel=0.02)
    assert nc < 0.0  # the carrier springs back
    # brakes off, equal drive, no twist yet: the carrier accelerates alone in the first step
    nc, tw, n2, n3, tb2, tb3, ts = driveline.driven_axle_spin(
        0.0, (0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 800.0, DT, dk
    )
    assert nc == pytest.approx(DT * dk.ratio * 800.0 / dk.carrier_inertia_kg_m2, rel=0.01)
    assert n2 == n3 > 0.0 and tb2 == pytest.approx(0.0, abs=1e-9) and tw[0] == tw[1] > 0.0


def test_body_forces_straight_ahead(p: PlantParams) -> None:
    k = plant_consts(p).body
    sfx, sfy, mz = body.body_frame_forces((1e3, 1e3, 2e3, 2e3), (0.0,) * 4, 1.0, 0.0, k)
    assert (sfx, sfy, mz) == (-6e3, 0.0, 0.0)  # braking forces, symmetric: no yaw
    _, _, mz = body.body_frame_forces((0.0, 1e3, 0.0, 2e3), (0.0,) * 4, 1.0, 0.0, k)
    assert mz < 0.0  # braking only the right wheels yaws the bus to the right (z up)
