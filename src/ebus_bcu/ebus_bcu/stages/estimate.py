"""Estimation stage of the BCU step: what the BCU can know about the motion this cycle.

Composes the estimator formulas (laws/estimation.py): reference speed and accelerometer offset, wheel slip and
acceleration, sensor plausibility (an excluded wheel takes its axle partner's slip and
acceleration), the online mass estimate, and the phase-plane terms T_steady and T_dyna of every
wheel (laws/phase_plane.py) with F_x from ``fx_estimator``:

- ``load``: F_x,i = m_hat * a * (dynamic load share of wheel i), m_hat an online mass estimate
  from the braking force balance. It is the axle-average force, not the wheel's own: a wheel
  past its friction peak does not see its own force drop, and T_dyna alone (gain J v k / r,
  ~4.5 kN m per unit slip at 10 m/s on a front wheel) is weaker than the tyre's negative slope
  there (~7 kN m per unit slip at lambda 0.3 on dry asphalt), so such a wheel locks. Measured:
  unladen wheels lock (snow unladen 5.9 s locked, slip RMS 0.62).
- ``torque_balance`` (default): each wheel's own force from its measured deceleration and brake
  torque, F_x,i r = T_b,i + J_i domega_i (T_b from the chamber pressure sensor and K_b, plus the
  MCU's reported motor torque on the rear). Then T_steady cancels the wheel's own tyre force the
  way the design model assumes, and the slip follows lambda* on every surface and load
  (measured epsilon 0.99-1.02, slip RMS 0.02-0.08, no lock).

Signs as in records.py (brake torque positive = braking, accelerations negative when
slowing down).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from ebus_bcu.laws import estimation as est
from ebus_bcu.laws.common import rear_wheel_torque_nm
from ebus_bcu.laws.phase_plane import effective_rate_1_s, phase_plane_torque
from ebus_bcu.records import B4, F4, N_WHEELS, REAR, Estimate, EstimatorState

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams
    from ebus_bcu.records import BcuInputs


#: Stamps closer than this to the nominal cycle count as one nominal cycle [s] (float noise).
SAMPLE_TOLERANCE_S = 1e-6


def sample_interval_s(state: EstimatorState, t_s: float, p: BcuParams) -> float:
    """Time between this sample and the one the state was last updated with [s].

    The nominal cycle in lockstep and batch runs (exactly ``cycle_s``, so those runs do not
    depend on float noise in the stamps); in a realtime run the stamps' own difference: the
    ECU's timer and the plant's run free, and under load either misses ticks. Integrating the
    accelerometer over a nominal cycle when 20 ms of the bus's time went by left the reference
    speed ever higher (6 % of the cycles missed put it 0.8 m/s above the bus on wet asphalt:
    every slip looked 0.1 too large and the ABS under-braked by a third). The caller does not
    step the estimator on a sample it has already seen (`ebus_bcu.app.BcuApp.cycle`).
    """
    if not state.initialised:
        return p.cycle_s
    dt = t_s - state.t_s
    if dt <= 0.0 or abs(dt - p.cycle_s) < SAMPLE_TOLERANCE_S:
        return p.cycle_s
    return dt


def estimate(
    state: EstimatorState, inp: BcuInputs, p: BcuParams
) -> tuple[EstimatorState, Estimate]:
    """One cycle of estimation (see the module docstring)."""
    dt = sample_interval_s(state, inp.t_s, p)
    for name in ("wheel_speed_rad_s", "chamber_pressure_pa"):
        if len(getattr(inp, name)) != N_WHEELS:
            raise ValueError(f"BcuInputs.{name}: expected {N_WHEELS} values (fl, fr, rl, rr)")
    omega = tuple(float(w) for w in inp.wheel_speed_rad_s)
    ground = est.wheel_ground_speeds_mps(omega, inp.yaw_rate_rad_s, p)
    if not state.initialised:
        state = replace(
            state, initialised=True, v_ref_mps=max(max(ground), 0.0), omega_prev_rad_s=omega
        )
    supply = inp.foot_valve_pressure_pa
    braking = supply > p.braking_pressure_pa
    # the accelerometer less its offset as learnt while rolling freely (laws/estimation.py)
    ax = inp.accel_x_mps2 - state.accel_offset_mps2
    prev_ground = est.wheel_ground_speeds_mps(state.omega_prev_rad_s, inp.yaw_rate_rad_s, p)
    accel = tuple(
        est.filtered_derivative(
            prev_ground[i], ground[i], state.wheel_accel_mps2[i], p.wheel_accel_tau_s, dt
        )
        for i in range(N_WHEELS)
    )
    usable = [not h.excluded for h in state.sensors]
    pneu_now = pneumatic_now_nm(inp, p)
    tb_now = brake_torque_now_nm(inp, p, pneu_now)
    # a wheel accelerating like the body runs at a steady slip (not spinning up, not dropping)
    settled = [abs(accel[i] - ax) < p.vref_free_accel_margin_mps2 for i in range(N_WHEELS)]
    # no brake torque on it either: the wheel rolls at the vehicle's speed
    free = [abs(tb_now[i]) < p.vref_free_wheel_torque_nm and settled[i] for i in range(N_WHEELS)]
    v_ref = est.reference_speed(state.v_ref_mps, ground, usable, free, settled, ax, braking, p, dt)
    offset = est.accel_offset_update(
        state.accel_offset_mps2, state.v_ref_mps, ground, usable, ax, braking, p, dt
    )
    sensors = tuple(
        est.check_sensor(
            state.sensors[i],
            state.omega_prev_rad_s[i],
            omega[i],
            ground[i],
            v_ref,
            inp.chamber_pressure_pa[i],
            p,
            motor_axle_mean_mps(i, ground, usable),
        )
        for i in range(N_WHEELS)
    )
    excluded = tuple(h.excluded for h in sensors)
    raw_slip = [est.slip(v_ref, ground[i], p) for i in range(N_WHEELS)]
    slip, acc, axle_dead = control_view(raw_slip, accel, excluded)

    mass = state.mass_kg
    if inp.mcu_valid and not any(excluded):
        mass = est.mass_update(mass, tb_now, accel, ax, p)

    t_st, t_dy = phase_plane_terms(tb_now, accel, slip, excluded, ax, v_ref, mass, p)
    gains = p.brake_gain_nm_per_pa
    demand = tuple(est.pneumatic_torque_nm(supply, gains[i], p) for i in range(N_WHEELS))

    new_state = EstimatorState(True, v_ref, offset, mass, omega, accel, sensors, inp.t_s)
    out = Estimate(
        v_ref_mps=v_ref,
        accel_x_mps2=ax,
        mass_kg=mass,
        excluded=excluded,
        axle_dead=axle_dead,
        slip=slip,
        wheel_accel_mps2=acc,
        t_steady_nm=t_st,
        t_dyna_nm=t_dy,
        demand_nm=demand,
        pneumatic_nm=pneu_now,
        foot_valve_pressure_pa=supply,
        braking=braking,
        abs_allowed=braking and v_ref > p.abs_min_speed_mps,
        excluded_s=tuple(h.excluded_s for h in sensors),
    )
    return new_state, out


def motor_axle_mean_mps(
    i: int, ground_mps: Sequence[float], usable: Sequence[bool]
) -> float | None:
    """Mean ground speed of wheel i's axle when it is the motor's (rear, open differential)
    and the partner's sensor is usable, else None (`ebus_bcu.laws.estimation.check_sensor`)."""
    if i not in REAR or not usable[est.AXLE_PARTNER[i]]:
        return None
    return (ground_mps[REAR[0]] + ground_mps[REAR[1]]) / 2.0


def pneumatic_now_nm(inp: BcuInputs, p: BcuParams) -> F4:
    """Pneumatic brake torque on each wheel now, from the pressure sensors."""
    gains = p.brake_gain_nm_per_pa
    a, b, c, d = (
        est.pneumatic_torque_nm(inp.chamber_pressure_pa[i], gains[i], p) for i in range(N_WHEELS)
    )
    return (a, b, c, d)


def brake_torque_now_nm(inp: BcuInputs, p: BcuParams, pneu_now: F4) -> list[float]:
    """Brake torque on each wheel now: ``pneu_now`` (`pneumatic_now_nm`, from the pressure
    sensors) + the motor's reported share on the rear (0 without a valid MCU status)."""
    motor_wheel_now = rear_wheel_torque_nm(inp.mcu_actual_torque_nm, p) if inp.mcu_valid else 0.0
    return [pneu_now[i] + (motor_wheel_now if i in REAR else 0.0) for i in range(N_WHEELS)]


def control_view(
    raw_slip: Sequence[float], accel_mps2: Sequence[float], excluded: Sequence[bool]
) -> tuple[F4, F4, B4]:
    """(slip, wheel acceleration, axle dead) the strategies act on: a wheel whose sensor is
    excluded takes its axle partner's values; with both excluded the axle is dead."""
    slip, acc = list(raw_slip), list(accel_mps2)
    axle_dead = [False] * N_WHEELS
    for i in range(N_WHEELS):
        j = est.AXLE_PARTNER[i]
        if excluded[i] and excluded[j]:
            axle_dead[i] = True
        elif excluded[i]:
            slip[i], acc[i] = raw_slip[j], accel_mps2[j]
    return tuple(slip), tuple(acc), tuple(axle_dead)


def phase_plane_terms(
    brake_torque_nm: Sequence[float],
    accel_mps2: Sequence[float],
    slip: Sequence[float],
    excluded: Sequence[bool],
    accel_x_mps2: float,
    v_ref_mps: float,
    mass_kg: float,
    p: BcuParams,
) -> tuple[F4, F4]:
    """(T_steady, T_dyna) of every wheel, F_x by ``fx_estimator`` (module docstring);
    ``accel_mps2`` each wheel's own, ``slip`` the control view."""
    r = p.wheel_radius_m
    decel = max(-accel_x_mps2, 0.0)
    shares = est.axle_load_shares(decel, p)
    inertia = p.wheel_inertia_kg_m2
    k_eff = effective_rate_1_s(p.phase_plane_rate_1_s, p.cycle_s, p.phase_plane_discrete)
    t_st, t_dy = [0.0] * N_WHEELS, [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        if p.fx_estimator == "torque_balance" and not excluded[i]:
            # the wheel's own force: J domega = F_x r - T_b  =>  F_x = (T_b + J domega) / r
            fx = max(0.0, (brake_torque_nm[i] + inertia[i] * accel_mps2[i] / r) / r)
        else:
            fx = shares[i] * mass_kg * decel  # measured deceleration x estimated load share
        tp = phase_plane_torque(fx, decel, slip[i], v_ref_mps, p.slip_target, k_eff, r, inertia[i])
        t_st[i], t_dy[i] = tp.steady_nm, tp.dyna_nm
    return tuple(t_st), tuple(t_dy)
