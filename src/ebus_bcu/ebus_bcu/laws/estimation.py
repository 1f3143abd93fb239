"""What the BCU can know about the motion: reference speed, wheel slip and acceleration, loads.

The BCU never sees ground truth. It has four wheel-speed sensors, the chamber and foot-valve
pressure sensors, a body accelerometer (``accel_x_mps2``, negative when braking) and a yaw-rate
sensor, plus the MCU's reported torque. Everything here is a pure function of those.

Conventions: wheel order fl, fr, rl, rr; slip ``lambda = (v - omega r) / max(v, v_eps)``,
positive in braking; wheel ground speed ``omega r`` in m/s; wheel acceleration ``domega r`` in
m/s^2 (negative when the wheel slows down).

Every function here is in the subset of Python numba compiles (the estimate stage's kernel,
stages/estimate.py, calls them compiled or interpreted, with the same results bit for bit):
loops rather than comprehensions, ``p`` anything with `BcuParams`' attributes (the parameters
themselves, or the stage's view of them), a sensor's health as the values of `SensorHealth`'s
fields at the offsets ``H_*`` of a flat sequence.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ebus_bcu import rows
from ebus_bcu.records import SensorHealth

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ebus_bcu.params import BcuParams

LEFT = (True, False, True, False)
FRONT = (True, True, False, False)
AXLE_PARTNER = (1, 0, 3, 2)

#: A sensor's health as a flat row: `SensorHealth`'s row (ebus_bcu.rows: its fields in their
#: order, booleans and counts as floats), read and written through these offsets.
_HEALTH = rows.layout(SensorHealth)
HEALTH_SIZE = _HEALTH.size
H_EXCLUDED = _HEALTH.at("excluded")
H_EXCLUDED_S = _HEALTH.at("excluded_s")
H_OVERSPEED = _HEALTH.at("overspeed_cycles")
H_FROZEN = _HEALTH.at("frozen_cycles")
H_FROZEN_REF = _HEALTH.at("frozen_ref_mps")
H_ZERO_S = _HEALTH.at("zero_s")
H_SINCE_DEEP = _HEALTH.at("since_deep_s")
HEALTH_DEFAULT = tuple(rows.to_row(SensorHealth()))  # a fresh sensor's row


def largest(values: Sequence[float]) -> float:
    """``max(values)`` as Python's ``max`` picks it (the first of equals; a later value replaces
    the one kept only when greater), for the compiled code too."""
    m = values[0]
    for i in range(1, len(values)):
        if values[i] > m:
            m = values[i]
    return m


def wheel_ground_speeds_mps(
    wheel_speed_rad_s: Sequence[float], yaw_rate_rad_s: float, p: BcuParams
) -> tuple[float, ...]:
    """Wheel circumferential speeds moved to the vehicle centre line (yaw-rate corrected).

    In a left turn (yaw rate > 0) the right wheels roll faster by yaw * track / 2.
    """
    w = wheel_speed_rad_s
    return (
        wheel_ground_speed_mps(0, w[0], yaw_rate_rad_s, p),
        wheel_ground_speed_mps(1, w[1], yaw_rate_rad_s, p),
        wheel_ground_speed_mps(2, w[2], yaw_rate_rad_s, p),
        wheel_ground_speed_mps(3, w[3], yaw_rate_rad_s, p),
    )


def wheel_ground_speed_mps(
    i: int, omega_rad_s: float, yaw_rate_rad_s: float, p: BcuParams
) -> float:
    """Wheel ``i``'s `wheel_ground_speeds_mps`."""
    half_track = (p.track_front_m if FRONT[i] else p.track_rear_m) / 2.0
    side = 1.0 if LEFT[i] else -1.0
    return omega_rad_s * p.wheel_radius_m + side * yaw_rate_rad_s * half_track


def slip(v_ref_mps: float, wheel_ground_speed_mps: float, p: BcuParams) -> float:
    """Longitudinal slip of one wheel, positive in braking, clipped to [-1, 1].

    At standstill (v below v_eps) the denominator is v_eps, so slip stays finite and goes to 0.
    """
    s = (v_ref_mps - wheel_ground_speed_mps) / max(v_ref_mps, p.slip_speed_eps_mps)
    return min(1.0, max(-1.0, s))


def reference_speed(
    v_prev_mps: float,
    wheel_speeds_mps: Sequence[float],
    usable: Sequence[bool],
    free: Sequence[bool],
    settled: Sequence[bool],
    accel_x_mps2: float,
    braking: bool,
    p: BcuParams,
    dt_s: float | None = None,
) -> float:
    """Next vehicle reference speed estimate (m/s, >= 0), ``dt_s`` after the last (default the
    nominal cycle).

    Prediction by the accelerometer; correction by the wheels, never faster than
    ``vref_correction_limit_mps2`` beyond the accelerometer (so a jumping or dead sensor can
    drag the estimate only slowly, while the plausibility checks catch it). A free-rolling wheel
    (no brake torque on it and no spin-up under way, ``free``) runs at the vehicle's speed: the
    estimate follows the fastest free wheel both ways with ``vref_free_gain_1_s``. While every
    wheel is braked they run slower than the vehicle (they slip), so the fastest one pulls the
    estimate up firmly (``vref_up_gain_1_s``) but down only weakly (``vref_down_gain_1_s``,
    accelerometer drift), and down only when even the fastest wheel would slip more than
    ``vref_max_braked_slip``: pulling the estimate towards braked wheels at a plausible slip
    would ratchet it down on ice (every slip would look too small, the ABS would brake ever
    harder). Without braking every usable wheel rolls at the bus's speed and the estimate follows
    their mean (four sensors' noise averages; the fastest of four noisy readings would sit about
    one noise sd high, and the offset observer below would learn that error).

    A braked wheel pulls the estimate up only while it is ``settled``: accelerating like the
    body, so at a steady slip. A wheel spinning up after a pressure release overshoots the
    vehicle's speed for a few tens of milliseconds (the tyre's relaxation lag keeps driving it);
    following those peaks would ratchet the estimate up, make every slip look too large and
    release ever more pressure: a stop at a fraction of the adhesion. While any usable wheel is
    faster than the prediction, the estimate is not pulled down either.
    """
    dt = p.cycle_s if dt_s is None else dt_s
    v_pred = v_prev_mps + accel_x_mps2 * dt
    # the usable wheels' count, sum and fastest; the fastest free one; the fastest settled one
    # (sums from 0 and maxima as Python's sum and max give them)
    n, total, fastest = 0, 0.0, 0.0
    n_free, fastest_free, n_steady, fastest_steady = 0, 0.0, 0, 0.0
    for i in range(len(wheel_speeds_mps)):
        if not usable[i]:
            continue
        v = wheel_speeds_mps[i]
        total += v
        if n == 0 or v > fastest:
            fastest = v
        n += 1
        if free[i] or not braking:
            if n_free == 0 or v > fastest_free:
                fastest_free = v
            n_free += 1
        if settled[i]:
            if n_steady == 0 or v > fastest_steady:
                fastest_steady = v
            n_steady += 1
    if n == 0:
        return max(v_pred, 0.0)
    if not braking:  # every wheel rolls: their mean (the noise of four sensors averages)
        corr = min(1.0, p.vref_free_gain_1_s * dt) * (total / n - v_pred)
    elif n_free > 0:
        corr = min(1.0, p.vref_free_gain_1_s * dt) * (fastest_free - v_pred)
    elif fastest > v_pred:
        err = fastest_steady - v_pred if n_steady > 0 else 0.0
        corr = min(1.0, p.vref_up_gain_1_s * dt) * max(err, 0.0)
    else:  # every wheel slower: they slip; only an implausible slip says v_ref is too high
        bound = fastest / (1.0 - p.vref_max_braked_slip)
        corr = min(1.0, p.vref_down_gain_1_s * dt) * min(0.0, bound - v_pred)
    limit = p.vref_correction_limit_mps2 * dt
    return max(v_pred + min(limit, max(-limit, corr)), 0.0)


def accel_offset_update(
    offset_mps2: float,
    v_prev_mps: float,
    wheel_speeds_mps: Sequence[float],
    usable: Sequence[bool],
    accel_x_mps2: float,
    braking: bool,
    p: BcuParams,
    dt_s: float | None = None,
) -> float:
    """Next estimate of the accelerometer's offset (m/s^2; + when it reads less deceleration
    than the bus has). ``accel_x_mps2`` is the reading already corrected by ``offset_mps2``.

    Together with `reference_speed` this is a two-state observer (speed and offset): while not
    braking the wheels roll at the bus's speed, and a prediction that keeps running ahead of
    (behind) them means the accelerometer reads too little (too much) deceleration:
    offset' = -``vref_offset_gain_1_s2`` * (v_wheels - v_pred). With the speed gain
    ``vref_free_gain_1_s`` L1 the error poles are the roots of s^2 + L1 s + L2. A road slope
    looks the same and is what the stop will see, so it is learnt too. While braking the
    estimate is held (the wheels slip: they are no reference); it is bounded by
    ``vref_offset_limit_mps2``.
    """
    n, total = 0, 0.0
    for i in range(len(wheel_speeds_mps)):
        if usable[i]:
            total += wheel_speeds_mps[i]
            n += 1
    if braking or n == 0:
        return offset_mps2
    dt = p.cycle_s if dt_s is None else dt_s
    err = total / n - (v_prev_mps + accel_x_mps2 * dt)
    new = offset_mps2 - p.vref_offset_gain_1_s2 * err * dt
    limit = p.vref_offset_limit_mps2
    return min(limit, max(-limit, new))


def filtered_derivative(
    prev_value: float, value: float, prev_rate: float, tau_s: float, dt_s: float
) -> float:
    """First-order filtered finite difference (tau 0: the raw difference)."""
    raw = (value - prev_value) / dt_s
    a = dt_s / (tau_s + dt_s)
    return prev_rate + a * (raw - prev_rate)


def axle_load_shares(decel_mps2: float, p: BcuParams) -> tuple[float, ...]:
    """Share of the total weight on each wheel with quasi-static longitudinal load transfer.

    ``decel_mps2`` positive when braking; the shares sum to 1.
    """
    transfer = p.cg_height_m / p.wheelbase_m * decel_mps2 / p.gravity_mps2
    front = min(0.95, max(0.05, p.front_axle_load_share + transfer))
    return (front / 2, front / 2, (1 - front) / 2, (1 - front) / 2)


def pneumatic_torque_nm(pressure_pa: float, gain_nm_per_pa: float, p: BcuParams) -> float:
    """Brake torque the BCU believes a chamber pressure gives (braking positive)."""
    return gain_nm_per_pa * max(pressure_pa - p.brake_threshold_pa, 0.0)


def pressure_for_torque_pa(torque_nm: float, gain_nm_per_pa: float, p: BcuParams) -> float:
    """Chamber pressure target for a brake torque (0 = fully released)."""
    if torque_nm <= 0.0 or gain_nm_per_pa <= 0.0:
        return 0.0
    return p.brake_threshold_pa + torque_nm / gain_nm_per_pa


def mass_update(
    m_prev_kg: float,
    brake_torques_nm: Sequence[float],
    wheel_accel_mps2: Sequence[float],
    accel_x_mps2: float,
    p: BcuParams,
) -> float:
    """Online vehicle mass estimate from the braking force balance.

    Sum of tyre forces from the wheel torque balance, F_x r = T_b + J domega, plus the assumed
    resistance, divided by the measured deceleration, low-passed with ``mass_estimation_tau_s``
    and bounded to [mass_min_kg, mass_max_kg]. Updated only while decelerating firmly.
    """
    decel = -accel_x_mps2
    if p.mass_estimation_tau_s <= 0.0 or decel < p.mass_estimation_min_decel_mps2:
        return m_prev_kg
    r = p.wheel_radius_m
    force = p.resistance_force_n
    inertia = p.wheel_inertia_kg_m2
    for i in range(len(brake_torques_nm)):
        force += (brake_torques_nm[i] + inertia[i] * wheel_accel_mps2[i] / r) / r
    m_raw = min(p.mass_max_kg, max(p.mass_min_kg, force / decel))
    a = p.cycle_s / (p.mass_estimation_tau_s + p.cycle_s)
    return m_prev_kg + a * (m_raw - m_prev_kg)


def check_sensor(
    h: Sequence[float],
    at: int,
    out: Sequence[float],
    omega_prev_rad_s: float,
    omega_rad_s: float,
    ground_speed_mps: float,
    v_ref_mps: float,
    chamber_pressure_pa: float,
    p: BcuParams,
    axle_mean_mps: float = 0.0,
    on_motor_axle: bool = False,
) -> None:
    """Update one sensor's plausibility: its health at offset ``at`` of ``h`` (a flat row,
    `H_*`) to the same offset of ``out``; exclusion is latched (until the BCU
    restarts).

    Implausible: (a) faster than the reference by more than ``sensor_overspeed_margin_mps`` + 10 %
    for ``sensor_overspeed_cycles`` (a braked wheel cannot outrun the bus; jumps and spikes).
    On the motor's axle (``on_motor_axle``, the partner's sensor not excluded) ``axle_mean_mps``
    is the mean ground speed of its two wheels: through the open differential one wheel
    turns faster by what the other loses (up to twice the carrier's speed, its partner locked),
    so there the overspeed counts only when the axle's mean outruns the bus as well; nor within
    ``tyre_relaxation_length_m`` / ``sensor_check_min_speed_mps`` of a reading deeper than
    ``sensor_spin_up_slip`` (a wheel released from a lock overshoots the bus while its tyre's force
    lags);
    (b) a non-zero reading frozen for ``sensor_stuck_cycles`` while the reference changed by
    ``sensor_stuck_ref_change_mps``; (c) standing for ``sensor_zero_max_s`` with its brake released
    while the bus moves (a released wheel spins up within a few tens of ms).
    """
    if h[at + H_EXCLUDED] != 0.0:
        for k in range(HEALTH_SIZE):
            out[at + k] = h[at + k]
        out[at + H_EXCLUDED_S] = h[at + H_EXCLUDED_S] + p.cycle_s
        return
    if not math.isfinite(omega_rad_s):
        for k in range(HEALTH_SIZE):
            out[at + k] = HEALTH_DEFAULT[k]
        out[at + H_EXCLUDED] = 1.0
        return
    checking = v_ref_mps > p.sensor_check_min_speed_mps
    limit = 1.1 * v_ref_mps + p.sensor_overspeed_margin_mps
    over = checking and ground_speed_mps > limit
    if over and on_motor_axle:
        over = axle_mean_mps > limit  # the differential, not the sensor, when the mean is plausible
    # a wheel released from a deep slip spins up past the bus while its tyre's force lags the
    # slip by the relaxation time sigma / v (plant tyre.py), longest at the slowest checked
    # speed: no overspeed counts within it
    deep = checking and ground_speed_mps < (1.0 - p.sensor_spin_up_slip) * v_ref_mps
    since_deep = 0.0 if deep else h[at + H_SINCE_DEEP] + p.cycle_s
    if since_deep < p.tyre_relaxation_length_m / p.sensor_check_min_speed_mps:
        over = False
    overspeed = h[at + H_OVERSPEED] + 1.0 if over else 0.0
    # "non-zero" and "standing" are the sensor's own reading, not the ground speed: the yaw
    # correction gives a locked wheel 0.36 m/s of ground speed at 0.35 rad/s of yaw rate
    # (no_abs on split mu), and its reading, 0 every cycle, looked like a frozen non-zero one
    reading_mps = abs(omega_rad_s) * p.wheel_radius_m
    if abs(omega_rad_s - omega_prev_rad_s) < 1e-9 and reading_mps > p.sensor_zero_speed_mps:
        frozen = h[at + H_FROZEN] + 1.0
        frozen_ref = h[at + H_FROZEN_REF] if h[at + H_FROZEN] > 0.0 else v_ref_mps
    else:
        frozen, frozen_ref = 0.0, v_ref_mps
    standing = (
        checking
        and reading_mps <= p.sensor_zero_speed_mps
        and chamber_pressure_pa <= p.sensor_zero_release_pa
    )
    zero_s = h[at + H_ZERO_S] + p.cycle_s if standing else 0.0
    excluded = (
        overspeed >= p.sensor_overspeed_cycles
        or (
            frozen >= p.sensor_stuck_cycles
            and abs(v_ref_mps - frozen_ref) > p.sensor_stuck_ref_change_mps
        )
        or zero_s >= p.sensor_zero_max_s
    )
    out[at + H_EXCLUDED] = 1.0 if excluded else 0.0
    out[at + H_EXCLUDED_S] = 0.0
    out[at + H_OVERSPEED] = overspeed
    out[at + H_FROZEN] = frozen
    out[at + H_FROZEN_REF] = frozen_ref
    out[at + H_ZERO_S] = zero_s
    out[at + H_SINCE_DEEP] = since_deep
