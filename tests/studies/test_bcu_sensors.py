"""Estimation and wheel-speed sensor plausibility: reference speed, slip at standstill, stuck,
dropped-out and jumping sensors, select-low with the axle partner."""

from __future__ import annotations

import numpy as np
import pytest

from ebus_bcu.bcu import initial_state, step
from ebus_bcu.design_model import BusConfig, simulate_stop
from ebus_bcu.laws import estimation as est
from ebus_bcu.laws.common import lowpass
from ebus_bcu.params import load_bcu_params
from ebus_bcu.records import BcuInputs, SensorHealth
from helpers.bcu_records import check_sensor
from helpers.params import REALISTIC_SENSOR_NOISE

P = load_bcu_params()
R = P.wheel_radius_m


def test_slip_sign_and_standstill() -> None:
    assert est.slip(10.0, 9.0, P) == pytest.approx(0.1)
    assert est.slip(10.0, 11.0, P) == pytest.approx(-0.1)
    # standstill: finite, and zero for a wheel at rest with the bus at rest
    assert est.slip(0.0, 0.0, P) == 0.0
    assert est.slip(0.1, 0.0, P) == pytest.approx(0.1 / P.slip_speed_eps_mps)
    assert -1.0 <= est.slip(0.0, 5.0, P) <= 1.0


def test_yaw_rate_correction_moves_wheels_to_the_centre_line() -> None:
    v, yaw = 10.0, 0.3
    wheel = []
    for i in range(4):
        half = (P.track_front_m if i < 2 else P.track_rear_m) / 2
        side = 1.0 if i in (0, 2) else -1.0
        wheel.append((v - side * yaw * half) / R)  # left wheels slower in a left turn
    ground = est.wheel_ground_speeds_mps(wheel, yaw, P)
    np.testing.assert_allclose(ground, [v] * 4, rtol=1e-12)


def test_reference_speed_tracks_the_bus_through_abs_cycles() -> None:
    tr = simulate_stop(load_bcu_params(overrides={"strategy": "proposed"}), BusConfig(), 55 / 3.6)
    v = np.array(tr.v_mps)
    vref = np.array([o.v_ref_mps for o in tr.outputs])
    sel = v > 5.0  # above the ABS cut-off (below it the wheels may lock: accelerometer only)
    assert np.max(np.abs(vref[sel] - v[sel]) / v[sel]) < 0.03


def test_spin_up_overshoots_of_braked_wheels_do_not_ratchet_the_reference() -> None:
    """All wheels braked at 10 % slip; every 50 ms one wheel spins up after a release and
    overshoots the bus by 8 % for 30 ms (what the tyre's relaxation lag does). Only a wheel at a
    steady slip may pull the estimate up, so over 1 s the estimate stays on the accelerometer."""
    dt, ax, v0 = P.cycle_s, -7.0, 12.0
    usable, free = (True,) * 4, (False,) * 4
    vref = v = v0
    for k in range(100):
        v = v0 + ax * (k + 1) * dt
        wheels = [0.9 * v] * 4
        spinning = k % 5 < 3
        if spinning:
            wheels[k // 5 % 4] = 1.08 * v
        settled = [not (spinning and i == k // 5 % 4) for i in range(4)]
        vref = est.reference_speed(vref, wheels, usable, free, settled, ax, True, P)
    # the accelerometer's prediction, less the weak drift correction towards the slower wheels
    assert v - 0.05 < vref <= v + 1e-9
    # the same overshoots counted as settled ratchet the estimate up (what the gate prevents)
    vref = v0
    for k in range(100):
        v = v0 + ax * (k + 1) * dt
        wheels = [0.9 * v] * 4
        if k % 5 < 3:
            wheels[k // 5 % 4] = 1.08 * v
        vref = est.reference_speed(vref, wheels, usable, free, (True,) * 4, ax, True, P)
    assert vref > v + 0.5


@pytest.mark.parametrize(("wheel_slip", "pulled_down"), [(0.15, False), (0.45, True)])
def test_braked_wheels_at_a_plausible_slip_do_not_drag_the_reference_down(
    wheel_slip: float, pulled_down: bool
) -> None:
    """Ice: every wheel held at 15 % slip for 5 s with an exact accelerometer. Following the
    fastest braked wheel down would ratchet v_ref low (slips look small, the ABS brakes harder,
    the wheels lock); only an implausible common slip (45 % > vref_max_braked_slip) may."""
    dt, ax, v0 = P.cycle_s, -0.8, 22.0
    vref = v = v0
    for k in range(500):
        v = v0 + ax * (k + 1) * dt
        wheels = [(1.0 - wheel_slip) * v] * 4
        vref = est.reference_speed(
            vref, wheels, (True,) * 4, (False,) * 4, (True,) * 4, ax, True, P
        )
    if pulled_down:
        assert vref < v - 0.5
    else:
        assert vref == pytest.approx(v, abs=1e-9)


@pytest.mark.parametrize("bias", [-0.5, 0.3])
def test_accelerometer_offset_is_learnt_while_rolling_and_held_while_braking(bias: float) -> None:
    """The speed/offset observer: a bus coasting at -0.3 m/s^2, the accelerometer reading
    ``bias`` too little deceleration. After 0.5 s of free rolling the offset is known within
    0.05 m/s^2; braking then holds it (the wheels slip and are no reference)."""
    dt, a_true, v = P.cycle_s, -0.3, 15.0
    vref, offset = v, 0.0
    for _ in range(50):
        v += a_true * dt
        ax = a_true + bias - offset  # what the BCU uses: the reading less its learnt offset
        wheels, ok, free = [v] * 4, (True,) * 4, (True,) * 4
        new_offset = est.accel_offset_update(offset, vref, wheels, ok, ax, False, P)
        vref = est.reference_speed(vref, wheels, ok, free, (True,) * 4, ax, False, P)
        offset = new_offset
    assert offset == pytest.approx(bias, abs=0.05)
    assert vref == pytest.approx(v, abs=0.01)
    held = est.accel_offset_update(offset, vref, [0.8 * v] * 4, (True,) * 4, -6.0, True, P)
    assert held == offset


def test_rolling_reference_is_the_mean_of_the_wheels_not_the_fastest() -> None:
    """Not braking, every wheel rolls at the bus's speed and differs only by its sensor noise:
    the observer follows the mean of the four (the fastest of four noisy readings sits about one
    sd high, and the offset learnt against it came out +-0.1 m/s^2 from the truth in 0.5 s on
    the shipped sensors). Fixed readings 0.05 m/s apart: v_ref settles on their mean and the
    offset stays unlearnt (the mean is constant, the accelerometer reads 0)."""
    v = 12.0
    wheels = [v - 0.075, v - 0.025, v + 0.025, v + 0.075]
    vref, offset, ok = v, 0.0, (True,) * 4
    for _ in range(300):
        new_offset = est.accel_offset_update(offset, vref, wheels, ok, -offset, False, P)
        vref = est.reference_speed(vref, wheels, ok, ok, ok, -offset, False, P)
        offset = new_offset
    assert vref == pytest.approx(v, abs=1e-3)
    assert offset == pytest.approx(0.0, abs=1e-3)


@pytest.mark.parametrize("every", [1, 2, 3])
def test_reference_speed_integrates_the_real_interval_between_samples(every: int) -> None:
    """A realtime BCU's timer and the plant's run free: under load the BCU sees only every
    ``every``-th 10 ms sample (and may tick twice on one). Every wheel braked at 10 % slip, an
    exact accelerometer at -5 m/s^2 for 1.5 s: the estimate follows the bus within 0.05 m/s
    whatever the spacing of the samples. Integrating a nominal cycle per sample (and stepping
    again on a sample seen twice) it drifted up to 0.8, 3.2 and 4.6 m/s off for every = 1, 2, 3:
    what made realtime stops on wet asphalt 23-37 m against 22 m in a batch run."""
    from ebus_bcu.app import BcuApp, BcuIoInputs

    app = BcuApp(P)
    v0, ax, dt = 13.0, -5.0, P.cycle_s
    p_brake = 4.0e5  # Pa, a braked bus: above braking_pressure_pa
    roll = 30  # samples rolling at v0 first, unbraked: the estimate starts on the bus's speed
    for k in range(0, roll + 151, every):
        if k < roll:
            v, io = v0, BcuIoInputs((v0 / R,) * 4, (0.0,) * 4, 0.0, 0.0, 0.0, 0.0)
        else:  # braked from sample `roll` on (roll divides by every spacing)
            v, a = v0 + ax * (k - roll) * dt, ax if k > roll else 0.0
            io = BcuIoInputs((0.9 * v / R,) * 4, (p_brake,) * 4, p_brake, a, 0.0, 0.0)
        t_ns = round(k * dt * 1e9)
        for _ in range(2 if k % 7 == 0 else 1):  # some samples seen twice: answered once
            app.cycle(k, t_ns, io, _silent_bus())
        assert app.state.estimator.v_ref_mps == pytest.approx(v, abs=0.05), (k, every)


def _silent_bus():
    """The BCU's receiver with nothing received (the ABS path needs no CAN input)."""
    from ebus_msgs_py.canbus import CanReceiver

    return CanReceiver("BCU")


def test_learnt_offset_is_bounded() -> None:
    offset = 0.0
    for _ in range(1000):  # a wheel far slower than the prediction, for 10 s
        offset = est.accel_offset_update(offset, 20.0, [10.0] * 4, (True,) * 4, 0.0, False, P)
    assert offset == pytest.approx(P.vref_offset_limit_mps2)


def test_abs_keeps_its_figures_with_an_accelerometer_offset() -> None:
    """Closed loop, batch engine, snow at 50 km/h laden with realistic sensor noise: a +0.3 m/s^2
    accelerometer offset (1.7 deg of tilt) cost friction_only its adhesion (epsilon 0.55) while
    the BCU trusted the raw reading; learnt during the 0.5 s before braking, it costs < 0.02."""
    from ebus_sim.config.scenario import load
    from ebus_sim.engines.batch import run_batch

    scenario, _ = load("snow_50_laden")
    eps = {}
    for bias in (0.0, 0.3):
        ov = {"plant": REALISTIC_SENSOR_NOISE | {"sensor.accel_bias_mps2": bias}}
        eps[bias] = run_batch(scenario, "friction_only", overrides=ov).metrics["epsilon_peak"]
    assert eps[0.3] >= 0.75
    assert eps[0.3] == pytest.approx(eps[0.0], abs=0.02)


def test_a_settled_faster_wheel_corrects_a_low_estimate() -> None:
    """An estimate 0.5 m/s low (accelerometer drift) is pulled up by a wheel at steady slip,
    at most vref_correction_limit_mps2 beyond the accelerometer."""
    dt, ax = P.cycle_s, -5.0
    v, vref = 12.0, 11.5
    v_next = v + ax * dt
    out = est.reference_speed(
        vref, [0.97 * v_next] * 4, (True,) * 4, (False,) * 4, (True,) * 4, ax, True, P
    )
    pred = vref + ax * dt
    assert pred < out <= pred + P.vref_correction_limit_mps2 * dt + 1e-12


def inputs(t: float, wheel: tuple[float, ...], v: float) -> BcuInputs:
    return BcuInputs(
        t_s=t,
        wheel_speed_rad_s=wheel,
        chamber_pressure_pa=(300e3,) * 4,
        foot_valve_pressure_pa=300e3,
        accel_x_mps2=-3.0,
        yaw_rate_rad_s=0.0,
        vcu_demand_valid=True,
        regen_allowance_valid=True,
        mcu_valid=True,
        regen_allowance_nm=2500.0,
        regen_enable=True,
        mcu_avail_regen_nm=2500.0,
        mcu_avail_drive_nm=2500.0,
    )


def test_jumping_sensor_is_excluded_and_cannot_drag_the_reference() -> None:
    s, v, t = initial_state(P), 15.0, 0.0
    for _ in range(20):
        s, o = step(s, inputs(t, (0.97 * v / R,) * 4, v), P)
        t += P.cycle_s
        v -= 3.0 * P.cycle_s
    assert o.fault_sensor_mask == 0
    masks = []
    for _ in range(10):
        w = (0.97 * v / R,) * 4
        s, o = step(s, inputs(t, (1.6 * v / R, *w[1:]), v), P)  # fl jumps 60 % high
        masks.append(o.fault_sensor_mask)
        assert o.v_ref_mps < v + 0.1
        t += P.cycle_s
        v -= 3.0 * P.cycle_s
    first = masks.index(1)
    assert first + 1 == P.sensor_overspeed_cycles
    assert masks[-1] == 1  # latched


@pytest.mark.parametrize("surface", ["dry_asphalt", "wet_asphalt", "snow"])
@pytest.mark.parametrize(("wheel", "kind"), [(2, "stuck"), (0, "stuck"), (1, "zero"), (3, "zero")])
def test_implausible_sensor_excluded_and_its_wheel_follows_its_partner(
    surface, wheel, kind
) -> None:
    p = load_bcu_params(overrides={"strategy": "proposed"})
    t_fault = 0.6
    tr = simulate_stop(p, BusConfig(surface=surface), 55 / 3.6, sensor_fault=(wheel, kind, t_fault))
    masks = [o.fault_sensor_mask for o in tr.outputs]
    flagged = [t for t, m in zip(tr.t_s, masks, strict=True) if m & (1 << wheel)]
    assert flagged, "the faulty sensor was never excluded"
    assert masks[-1] == 1 << wheel  # only that one, latched
    delay = flagged[0] - t_fault
    # stuck: 15 frozen readings; dropout: ABS first vents the "locked" wheel, then 0.3 s
    assert delay <= (0.2 if kind == "stuck" else 0.8)
    partner = est.AXLE_PARTNER[wheel]
    k0 = tr.t_s.index(flagged[0])
    # the partner's measured pneumatic torque, low-passed as the BCU does (actuate.py), from
    # the start of the run; the unseen wheel's target stays within its ratios of it
    gains = p.brake_gain_nm_per_pa
    partner_nm, followed = 0.0, []
    for inp in tr.inputs:
        now = est.pneumatic_torque_nm(inp.chamber_pressure_pa[partner], gains[partner], p)
        partner_nm = lowpass(partner_nm, now, p.sensor_fault_partner_tau_s, p.cycle_s)
        followed.append(partner_nm)
    for k in range(k0, len(tr.outputs)):
        o, supply_pa = tr.outputs[k], tr.inputs[k].foot_valve_pressure_pa
        assert o.slip[wheel] == o.slip[partner]
        target_nm = est.pneumatic_torque_nm(o.pressure_target_pa[wheel], gains[wheel], p)
        supply_nm = est.pneumatic_torque_nm(supply_pa, gains[wheel], p)
        assert target_nm <= p.sensor_fault_max_ratio * followed[k] + 1.0
        assert target_nm >= min(p.sensor_fault_release_ratio * followed[k], supply_nm) - 1.0
    # no wheel (by ground truth) stays locked above 15 km/h, and the bus stops
    slip = np.array(tr.true_slip)
    fast = np.array(tr.v_mps) > 15 / 3.6
    assert ((slip > 0.95) & fast[:, None]).sum(axis=0).max() * 0.01 <= 0.1
    assert tr.v_mps[-1] < 1.0


def test_healthy_sensors_never_flagged_on_any_surface() -> None:
    for surface in ("dry_asphalt", "wet_asphalt", "snow", "ice"):
        for strategy in ("proposed", "friction_only", "no_abs"):
            p = load_bcu_params(overrides={"strategy": strategy})
            tr = simulate_stop(p, BusConfig(surface=surface), 50 / 3.6)
            assert all(o.fault_sensor_mask == 0 for o in tr.outputs), (surface, strategy)


def _rear_pair_cycles(rear: tuple[float, float], cycles: int = 10) -> list[int]:
    """Sensor masks of ``cycles`` BCU cycles at 8 m/s, 3 m/s^2, the front wheels rolling and
    the rear ones at ``rear`` x the bus speed (after 20 healthy cycles)."""
    s, v, t = initial_state(P), 8.0, 0.0
    for _ in range(20):
        s, o = step(s, inputs(t, (0.97 * v / R,) * 4, v), P)
        t, v = t + P.cycle_s, v - 3.0 * P.cycle_s
    masks = []
    for _ in range(cycles):
        w = (0.97 * v / R, 0.97 * v / R, rear[0] * v / R, rear[1] * v / R)
        s, o = step(s, inputs(t, w, v), P)
        masks.append(o.fault_sensor_mask)
        t, v = t + P.cycle_s, v - 3.0 * P.cycle_s
    return masks


def test_a_rear_wheel_outrunning_its_locked_partner_is_the_differential() -> None:
    """The motor drives the rear axle through an open differential: when one rear wheel locks,
    the other turns at up to twice the carrier's speed (regen_only's motor on wet asphalt: 9.1
    against the bus's 4.6 m/s). That is no sensor fault: its overspeed counts only when the
    axle's mean outruns the bus too."""
    assert _rear_pair_cycles((0.05, 1.9)) == [0] * 10
    assert _rear_pair_cycles((1.9, 0.05)) == [0] * 10


def test_a_rear_sensor_jumping_with_its_partner_rolling_is_still_excluded() -> None:
    """A rear reading 2.6 x the bus's with the partner rolling: the axle's mean (1.8 x) outruns
    the bus too, so the sensor is excluded as before, after sensor_overspeed_cycles."""
    masks = _rear_pair_cycles((0.97, 2.6))
    assert masks.index(8) + 1 == P.sensor_overspeed_cycles and masks[-1] == 8


@pytest.mark.parametrize("strategy", ["regen_only", "proposed_plus"])
def test_no_healthy_sensor_is_excluded_where_the_differential_spun_a_wheel_up(strategy) -> None:
    """The whole bus (batch engine): regen_only on wet asphalt locked a rear wheel by the motor,
    proposed_plus on split mu did; the other rear wheel's sensor was excluded, the lamp lit
    after the self-check."""
    from ebus_sim.config.scenario import load
    from ebus_sim.engines.batch import run_batch

    name = "wet_asphalt_50_laden" if strategy == "regen_only" else "split_mu_50_laden"
    scenario, _ = load(name)
    res = run_batch(scenario, strategy)
    assert res.diagnostics["bcu"]["fault_sensor_mask"] == 0
    lit = res.metrics["bcu_abs_warning_s"]
    assert lit == pytest.approx(P.warning_sensor_check_s, abs=2 * P.cycle_s)  # the self-check only


def test_a_locked_wheel_in_a_yawing_bus_is_not_a_frozen_sensor() -> None:
    """A locked wheel reads 0 every cycle; the yaw correction gives it 0.36 m/s of ground speed
    at 0.35 rad/s (no_abs on split mu). The stuck check wants a frozen non-zero *reading*, so it
    does not fire; a reading frozen at 2 m/s does, whatever the yaw."""

    def cycles(omega_rad_s: float, ground_mps: float) -> SensorHealth:
        h, v = SensorHealth(), 8.0
        for _ in range(3 * P.sensor_stuck_cycles):
            h = check_sensor(h, omega_rad_s, omega_rad_s, ground_mps, v, 8e5, P)
            v -= 0.05  # the reference moves on: 0.25 m/s per sensor_stuck_cycles
        return h

    assert not cycles(0.0, 0.36).excluded
    assert cycles(2.0 / R, 2.0 - 0.36).excluded


def _spin_up(overshoot_cycles: int) -> SensorHealth:
    """One sensor through the split-mu trace of a healthy dry front wheel at 5 m/s: locked
    (slip 0.8), released, spun up past the bus by the tyre's relaxation lag (1.9 x after 40 ms)
    for ``overshoot_cycles``, then rolling."""
    v, h, prev = 5.0, SensorHealth(), 0.0
    ratios = [0.97] * 5 + [0.2, 0.25, 0.5, 0.75, 1.0] + [1.9] * overshoot_cycles + [1.0] * 5
    for ratio in ratios:
        omega = ratio * v / R
        h = check_sensor(h, prev, omega, ratio * v, v, 5e5, P)
        prev, v = omega, v - 0.07
    return h


def test_a_wheel_spinning_up_from_a_lock_may_outrun_the_bus_for_the_tyres_relaxation_time():
    """The tyre's force lags the slip by sigma / v and drives a released wheel past the bus:
    a healthy sensor, not a jump (proposed_plus on split mu excluded it). Past the relaxation
    time at the slowest checked speed the overspeed counts again."""
    grace_s = P.tyre_relaxation_length_m / P.sensor_check_min_speed_mps
    within = round(grace_s / P.cycle_s) - 4  # the lock ends 4 cycles before the overshoot
    assert within >= P.sensor_overspeed_cycles - 1  # the overshoot the check counted before
    assert not _spin_up(within).excluded
    assert _spin_up(within + P.sensor_overspeed_cycles + 2).excluded
