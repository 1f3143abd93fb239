"""Estimation stage of the BCU step: what the BCU can know about the motion this cycle.

Composes the estimator formulas (laws/estimation.py): reference speed and accelerometer offset, wheel slip and
acceleration, sensor plausibility (an excluded wheel takes its axle partner's slip and
acceleration), the online mass estimate, and the phase-plane terms T_steady and T_dyna of every
wheel (laws/phase_plane.py) with F_x from ``fx_estimator``:

- ``load``: F_x,i = m_hat * a * (dynamic load share of wheel i), m_hat an online mass estimate
  from the braking force balance. It is the axle-average force, not the wheel's own: a wheel
  past its friction peak does not see its own force drop, and T_dyna alone (gain J v k / r,
  ~4.5 kN m per unit slip at 10 m/s on a front wheel) is weaker than the tyre's negative slope
  there (~7 kN m per unit slip at lambda 0.3 on dry asphalt), so such a wheel locks (unladen
  wheels do: docs/CONTROL.md).
- ``torque_balance`` (default): each wheel's own force from its measured deceleration and brake
  torque, F_x,i r = T_b,i + J_i domega_i (T_b from the chamber pressure sensor and K_b, plus the
  MCU's reported motor torque on the rear). Then T_steady cancels the wheel's own tyre force the
  way the design model assumes, and the slip follows lambda* on every surface and load.

Signs as in records.py (brake torque positive = braking, accelerations negative when
slowing down).

The stage is written once, in numba's subset of Python (`estimate_rows` and what it calls;
ebus_msgs_py.kernels), and runs compiled within the BCU step's kernel (ebus_bcu.bcu): the state a
flat float row with named offsets generated from `EstimatorState`'s field list (``S_*``, the
sensors' health at ``S_SENSORS`` with the offsets of laws/estimation.py; the estimator's part
is at offset 0 of the step's state row), the inputs the row of `BcuInputs` (``rows.U_*``), its
`Estimate` a row generated from that record's fields (``E_*``), and the parameters the view of
`BcuParams` (`ebus_bcu.rows.params_view`). `estimate` runs the stage alone on the records,
interpreted (tests, tools).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebus_bcu import rows
from ebus_bcu.laws import estimation
from ebus_bcu.laws.common import rear_wheel_torque_nm
from ebus_bcu.laws.estimation import (
    AXLE_PARTNER,
    H_EXCLUDED,
    H_EXCLUDED_S,
    HEALTH_SIZE,
    accel_offset_update,
    axle_load_shares,
    check_sensor,
    filtered_derivative,
    largest,
    mass_update,
    pneumatic_torque_nm,
    reference_speed,
    slip,
    wheel_ground_speeds_mps,
)
from ebus_bcu.laws.phase_plane import dyna_torque_nm, effective_rate_1_s, steady_torque_nm
from ebus_bcu.params import BcuParams
from ebus_bcu.records import N_WHEELS, REAR, Estimate, EstimatorState
from ebus_bcu.rows import (
    E_ABS_ALLOWED,
    E_AX,
    E_AXLE_DEAD,
    E_BRAKING,
    E_DEMAND,
    E_EXCLUDED,
    E_EXCLUDED_S,
    E_MASS,
    E_PNEUMATIC,
    E_SLIP,
    E_SUPPLY,
    E_T_DYNA,
    E_T_STEADY,
    E_V_REF,
    E_WHEEL_ACCEL,
    ESTIMATE_SIZE,
    U_AX,
    U_CHAMBER,
    U_MCU_VALID,
    U_MOTOR,
    U_OMEGA,
    U_SUPPLY,
    U_T,
    U_YAW,
    params_view,
)

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.records import BcuInputs


#: Stamps closer than this to the nominal cycle count as one nominal cycle [s] (float noise).
SAMPLE_TOLERANCE_S = 1e-6

# --- the rows' layouts, from the records' field lists (ebus_bcu.rows) ----------------------

_STATE = rows.layout(EstimatorState)
STATE_SIZE = _STATE.size
S_INITIALISED = _STATE.at("initialised")
S_V_REF = _STATE.at("v_ref_mps")
S_OFFSET = _STATE.at("accel_offset_mps2")
S_MASS = _STATE.at("mass_kg")
S_OMEGA = _STATE.at("omega_prev_rad_s")
S_ACCEL = _STATE.at("wheel_accel_mps2")
S_SENSORS = _STATE.at("sensors")
S_T = _STATE.at("t_s")

# the Estimate row's offsets E_* and its size ESTIMATE_SIZE: rows.py's (imported above)


# --- the stage's API: the records to the rows, the kernel, the rows to the records ----------


def estimate(
    state: EstimatorState, inp: BcuInputs, p: BcuParams
) -> tuple[EstimatorState, Estimate]:
    """One cycle of estimation (see the module docstring): `estimate_cycle` on the records'
    rows, interpreted (the BCU step runs it compiled, within its own kernel: ebus_bcu.bcu)."""
    for name in ("wheel_speed_rad_s", "chamber_pressure_pa"):
        if len(getattr(inp, name)) != N_WHEELS:
            raise ValueError(f"BcuInputs.{name}: expected {N_WHEELS} values (fl, fr, rl, rr)")
    y, out = [0.0] * STATE_SIZE, [0.0] * ESTIMATE_SIZE
    estimate_cycle(rows.to_row(state), rows.to_row(inp), params_view(p, False), y, out)
    return rows.from_row(EstimatorState, y), rows.from_row(Estimate, out)


# --- the kernel: one cycle of estimation on the rows ----------------------------------------


def estimate_cycle(x: Any, u: Any, pk: Any, y: Any, out: Any) -> int:
    """One cycle of estimation (the module docstring): state row ``x`` and input row ``u`` to the
    new state row ``y`` and the estimate row ``out``; ``pk`` holds the parameters' view at 0."""
    estimate_rows(x, u, pk[0], y, out)
    return 0


def estimate_rows(x: Any, u: Any, p: BcuParams, y: Any, out: Any) -> None:
    """`estimate_cycle` with the parameters' view ``p`` (the BCU step's kernel calls this; it
    writes the estimator's part of ``y`` only, at offset 0 of the step's state row)."""
    initialised = x[S_INITIALISED] != 0.0
    dt = sample_interval_s(initialised, x[S_T], u[U_T], p)
    omega = [0.0] * N_WHEELS
    omega_prev = [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        omega[i] = u[U_OMEGA + i]
        omega_prev[i] = x[S_OMEGA + i] if initialised else omega[i]
    yaw = u[U_YAW]
    ground = wheel_ground_speeds_mps(omega, yaw, p)
    v_prev = x[S_V_REF] if initialised else max(largest(ground), 0.0)
    supply = u[U_SUPPLY]
    braking = supply > p.braking_pressure_pa
    # the accelerometer less its offset as learnt while rolling freely (laws/estimation.py)
    ax = u[U_AX] - x[S_OFFSET]
    prev_ground = wheel_ground_speeds_mps(omega_prev, yaw, p)
    accel = [0.0] * N_WHEELS
    usable = [False] * N_WHEELS
    for i in range(N_WHEELS):
        accel[i] = filtered_derivative(
            prev_ground[i], ground[i], x[S_ACCEL + i], p.wheel_accel_tau_s, dt
        )
        usable[i] = x[S_SENSORS + i * HEALTH_SIZE + H_EXCLUDED] == 0.0
    pneu_now = pneumatic_now_nm(u, p)
    tb_now = brake_torque_now_nm(u, p, pneu_now)
    settled = [False] * N_WHEELS
    free = [False] * N_WHEELS
    for i in range(N_WHEELS):
        # a wheel accelerating like the body runs at a steady slip (not spinning up, not dropping)
        settled[i] = abs(accel[i] - ax) < p.vref_free_accel_margin_mps2
        # no brake torque on it either: the wheel rolls at the vehicle's speed
        free[i] = abs(tb_now[i]) < p.vref_free_wheel_torque_nm and settled[i]
    v_ref = reference_speed(v_prev, ground, usable, free, settled, ax, braking, p, dt)
    offset = accel_offset_update(x[S_OFFSET], v_prev, ground, usable, ax, braking, p, dt)
    excluded = [False] * N_WHEELS
    for i in range(N_WHEELS):
        at = S_SENSORS + i * HEALTH_SIZE
        mean, on_motor_axle = motor_axle_mean_mps(i, ground, usable)
        check_sensor(
            x, at, y, omega_prev[i], omega[i], ground[i], v_ref, u[U_CHAMBER + i], p, mean,
            on_motor_axle,
        )  # fmt: skip
        excluded[i] = y[at + H_EXCLUDED] != 0.0
    raw_slip = [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        raw_slip[i] = slip(v_ref, ground[i], p)
    slips, acc, axle_dead = control_view(raw_slip, accel, excluded)

    mass = x[S_MASS]
    if u[U_MCU_VALID] != 0.0 and not (excluded[0] or excluded[1] or excluded[2] or excluded[3]):
        mass = mass_update(mass, tb_now, accel, ax, p)

    t_st, t_dy = phase_plane_terms(tb_now, accel, slips, excluded, ax, v_ref, mass, p)
    demand = [0.0] * N_WHEELS
    excluded_s = [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        demand[i] = pneumatic_torque_nm(supply, p.brake_gain_nm_per_pa[i], p)
        excluded_s[i] = y[S_SENSORS + i * HEALTH_SIZE + H_EXCLUDED_S]

    abs_allowed = braking and v_ref > p.abs_min_speed_mps
    put_state(y, v_ref, offset, mass, omega, accel, u[U_T])
    put_estimate(
        out,
        v_ref_mps=v_ref,
        accel_x_mps2=ax,
        mass_kg=mass,
        excluded=excluded,
        axle_dead=axle_dead,
        slip=slips,
        wheel_accel_mps2=acc,
        t_steady_nm=t_st,
        t_dyna_nm=t_dy,
        demand_nm=demand,
        pneumatic_nm=pneu_now,
        foot_valve_pressure_pa=supply,
        braking=braking,
        abs_allowed=abs_allowed,
        excluded_s=excluded_s,
    )


def sample_interval_s(initialised: bool, t_prev_s: float, t_s: float, p: BcuParams) -> float:
    """Time between this sample (``t_s``) and the one the state was last updated with
    (``t_prev_s``, if ``initialised``) [s].

    The nominal cycle in lockstep and batch runs (exactly ``cycle_s``, so those runs do not
    depend on float noise in the stamps); in a realtime run the stamps' own difference: the
    ECU's timer and the plant's run free, and under load either misses ticks. Integrating the
    accelerometer over a nominal cycle when 20 ms of the bus's time went by left the reference
    speed ever higher (6 % of the cycles missed put it 0.8 m/s above the bus on wet asphalt:
    every slip looked 0.1 too large and the ABS under-braked by a third). The caller does not
    step the estimator on a sample it has already seen (`ebus_bcu.app.BcuApp.cycle`).
    """
    if not initialised:
        return p.cycle_s
    dt = t_s - t_prev_s
    if dt <= 0.0 or abs(dt - p.cycle_s) < SAMPLE_TOLERANCE_S:
        return p.cycle_s
    return dt


def motor_axle_mean_mps(i: int, ground_mps: Sequence[float], usable: Sequence[bool]) -> tuple:
    """(mean ground speed of wheel i's axle, True) when it is the motor's (rear, open
    differential) and the partner's sensor is usable, else (0.0, False)
    (`ebus_bcu.laws.estimation.check_sensor`)."""
    if estimation.FRONT[i] or not usable[AXLE_PARTNER[i]]:
        return 0.0, False
    return (ground_mps[REAR[0]] + ground_mps[REAR[1]]) / 2.0, True


def pneumatic_now_nm(u: Any, p: BcuParams) -> list[float]:
    """Pneumatic brake torque on each wheel now, from the pressure sensors (input row ``u``)."""
    out = [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        out[i] = pneumatic_torque_nm(u[U_CHAMBER + i], p.brake_gain_nm_per_pa[i], p)
    return out


def brake_torque_now_nm(u: Any, p: BcuParams, pneu_now: Sequence[float]) -> list[float]:
    """Brake torque on each wheel now: ``pneu_now`` (`pneumatic_now_nm`, from the pressure
    sensors) + the motor's reported share on the rear (0 without a valid MCU status)."""
    valid = u[U_MCU_VALID] != 0.0
    motor_wheel_now = rear_wheel_torque_nm(u[U_MOTOR], p) if valid else 0.0
    out = [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        out[i] = pneu_now[i] + (0.0 if estimation.FRONT[i] else motor_wheel_now)
    return out


def control_view(
    raw_slip: Sequence[float], accel_mps2: Sequence[float], excluded: Sequence[bool]
) -> tuple[list[float], list[float], list[bool]]:
    """(slip, wheel acceleration, axle dead) the strategies act on: a wheel whose sensor is
    excluded takes its axle partner's values; with both excluded the axle is dead."""
    slips = [0.0] * N_WHEELS
    acc = [0.0] * N_WHEELS
    axle_dead = [False] * N_WHEELS
    for i in range(N_WHEELS):
        j = AXLE_PARTNER[i]
        slips[i], acc[i] = raw_slip[i], accel_mps2[i]
        if excluded[i] and excluded[j]:
            axle_dead[i] = True
        elif excluded[i]:
            slips[i], acc[i] = raw_slip[j], accel_mps2[j]
    return slips, acc, axle_dead


def phase_plane_terms(
    brake_torque_nm: Sequence[float],
    accel_mps2: Sequence[float],
    slips: Sequence[float],
    excluded: Sequence[bool],
    accel_x_mps2: float,
    v_ref_mps: float,
    mass_kg: float,
    p: BcuParams,
) -> tuple[list[float], list[float]]:
    """(T_steady, T_dyna) of every wheel, F_x by ``fx_estimator`` (module docstring);
    ``accel_mps2`` each wheel's own, ``slips`` the control view."""
    r = p.wheel_radius_m
    decel = max(-accel_x_mps2, 0.0)
    shares = axle_load_shares(decel, p)
    inertia = p.wheel_inertia_kg_m2
    k_eff = effective_rate_1_s(p.phase_plane_rate_1_s, p.cycle_s, p.phase_plane_discrete)
    t_st, t_dy = [0.0] * N_WHEELS, [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        if p.fx_torque_balance and not excluded[i]:
            # the wheel's own force: J domega = F_x r - T_b  =>  F_x = (T_b + J domega) / r
            fx = max(0.0, (brake_torque_nm[i] + inertia[i] * accel_mps2[i] / r) / r)
        else:
            fx = shares[i] * mass_kg * decel  # measured deceleration x estimated load share
        t_st[i] = steady_torque_nm(fx, decel, slips[i], r, inertia[i])
        t_dy[i] = dyna_torque_nm(slips[i], p.slip_target, v_ref_mps, r, inertia[i], k_eff)
    return t_st, t_dy


def put_state(
    y: Any,
    v_ref_mps: float,
    offset_mps2: float,
    mass_kg: float,
    omega: Sequence[float],
    accel: Sequence[float],
    t_s: float,
) -> None:
    """The new state's row ``y`` but the sensors' health (`check_sensor` wrote it)."""
    y[S_INITIALISED] = 1.0
    y[S_V_REF] = v_ref_mps
    y[S_OFFSET] = offset_mps2
    y[S_MASS] = mass_kg
    for i in range(N_WHEELS):
        y[S_OMEGA + i] = omega[i]
        y[S_ACCEL + i] = accel[i]
    y[S_T] = t_s


def put_estimate(
    out: Any,
    v_ref_mps: float,
    accel_x_mps2: float,
    mass_kg: float,
    excluded: Sequence[bool],
    axle_dead: Sequence[bool],
    slip: Sequence[float],
    wheel_accel_mps2: Sequence[float],
    t_steady_nm: Sequence[float],
    t_dyna_nm: Sequence[float],
    demand_nm: Sequence[float],
    pneumatic_nm: Sequence[float],
    foot_valve_pressure_pa: float,
    braking: bool,
    abs_allowed: bool,
    excluded_s: Sequence[float],
) -> None:
    """The `Estimate` row ``out``, by its fields' names (booleans as 1.0 and 0.0)."""
    out[E_V_REF] = v_ref_mps
    out[E_AX] = accel_x_mps2
    out[E_MASS] = mass_kg
    out[E_SUPPLY] = foot_valve_pressure_pa
    out[E_BRAKING] = 1.0 if braking else 0.0
    out[E_ABS_ALLOWED] = 1.0 if abs_allowed else 0.0
    for i in range(N_WHEELS):
        out[E_EXCLUDED + i] = 1.0 if excluded[i] else 0.0
        out[E_AXLE_DEAD + i] = 1.0 if axle_dead[i] else 0.0
        out[E_SLIP + i] = slip[i]
        out[E_WHEEL_ACCEL + i] = wheel_accel_mps2[i]
        out[E_T_STEADY + i] = t_steady_nm[i]
        out[E_T_DYNA + i] = t_dyna_nm[i]
        out[E_DEMAND + i] = demand_nm[i]
        out[E_PNEUMATIC + i] = pneumatic_nm[i]
        out[E_EXCLUDED_S + i] = excluded_s[i]
