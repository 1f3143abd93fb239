"""The electric city bus plant: pure, fixed-step, deterministic (no rclpy).

Models (DESIGN section 4):
- body: longitudinal, lateral and yaw motion in the body frame (x forward, y left, z up) plus
  four wheel spins (7 DOF); quasi-static longitudinal and lateral load transfer (from the previous
  step's accelerations), air drag 0.5 rho C_D A v^2 and rolling resistance f_r * sum(F_z), both
  applied at the body as Coulomb-like resistances that never reverse the motion;
- wheels: J * domega = T_drive - T_brake + r * F_xb (F_xb the tyre force, braking positive);
  the rear wheels are driven through gearbox and final drive (i = i_g * i_0) and an open
  differential (equal torque i * T_m / 2 on each rear wheel); the motor inertia J_pt couples
  them (motor speed = i * (omega_rl + omega_rr) / 2). The tyre force is linearised in omega
  (linearly implicit Euler) because the tyre-wheel mode is faster than 1 kHz at low speed; the
  friction brake is an implicit Coulomb friction (a stopped wheel with the brake on stays at 0);
- tyre: slip lambda = (v_x - omega r) / max(|v_x|, |omega r|, v_eps) (positive in braking; equals
  DESIGN's definition in braking and stays bounded in drive and at standstill); lateral slip
  s_y = k * v_y / max(|v_x|, v_eps) with k = k_y + (1 - k_y) |lambda| (k_y, per axle, sets the
  cornering stiffness of the rolling tyre; k -> 1 at lock so that a sliding tyre's force opposes
  its sliding velocity, as in Kiencke-Nielsen's unscaled form); combined slip by the
  Burckhardt / Kiencke-Nielsen resultant slip s = hypot(lambda, s_y): |F| = mu(s) F_z shared in
  proportion lambda : s_y (a friction circle in slip space: it saturates the lateral force and
  trades it against the longitudinal one); optional longitudinal relaxation length sigma
  (d lambda_r/dt = |v| / sigma * (lambda - lambda_r)), faded out below
  tyre.relaxation_fade_speed_mps so a stopped tyre stores no slip. The body's v_x update is also
  linearly implicit in the tyre force, so a braked bus comes to rest without oscillating;
- pneumatic brake per wheel: three-state modulator (INFLATE: chamber <-> delayed foot-valve line,
  HOLD, EXHAUST: chamber -> atmosphere), compressible orifice mass flow (choked below the
  critical pressure ratio), chamber pressure from the control-volume energy balance
  dP/dt = gamma R T / V * dm/dt, line dead time between foot valve and modulator, brake torque
  K_b * max(P - P_thr, 0);
- motor: first-order torque response (tau_m) to the shaft torque command, clipped to the envelope
  (T_max below base speed, P_max / omega above, regen faded out at low speed, and the battery's
  power and current limits through the efficiency) before and after the lag, so the plant never
  exceeds it whatever the MCU asks;
- battery: R-int with OCV(SOC) (table at SOC 0, 0.1, ..., 1), SOC integrated from the current,
  terminal energy integral V * I (discharge positive), regen energy = charge energy at the
  terminals.

Sign conventions: wheel brake torque positive = braking; motor shaft torque positive = driving,
negative = regenerative; tyre F_x positive = braking; current positive = discharge. Pressures
are gauge. Wheel order (fl, fr, rl, rr) = ebus_msgs_py.constants.WHEELS. Valve commands: +1 inflate, 0 hold, -1 exhaust
(= VALVE_INFLATE, VALVE_HOLD, VALVE_EXHAUST).

Dead time: the line is a buffer of round(brake.line_dead_time_s / dt_s) past foot-valve pressures
held in the state (rebuilt if dt_s changes). Inputs are checked: a non-finite input or a valve
state other than +1/0/-1 raises ValueError rather than poisoning the state.

Energy (all J, accumulated by ``step`` with mid-step velocities so that the discrete balance
closes): kinetic energy lost = brake_work + tyre_slip_work + drag_work + rolling_work
- motor_shaft_work (shaft work positive when the motor drives).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

from .params import PlantParams
from .road import Road

Quad = tuple[float, float, float, float]

INFLATE, HOLD, EXHAUST = VALVE_INFLATE, VALVE_HOLD, VALVE_EXHAUST

# builds a PlantState without the Python-level NamedTuple __new__ (a C call; hot path only)
_new_state = tuple.__new__
_WHEEL_INDEX = (0, 1, 2, 3)


class PlantInputs(NamedTuple):
    """Actuator and driver inputs held over one step (a NamedTuple: built every step, cheaply).

    valve_cmd: per wheel +1 inflate, 0 hold, -1 exhaust. motor_torque_cmd_nm: shaft, + drives.
    pedal: 0..1 brake pedal travel (sets the foot-valve pressure). steer_rad: road-wheel angle
    demand (+ left); the steering system follows it at a limited rate.
    """

    valve_cmd: tuple[int, int, int, int] = (INFLATE, INFLATE, INFLATE, INFLATE)
    motor_torque_cmd_nm: float = 0.0
    pedal: float = 0.0
    steer_rad: float = 0.0


class PlantState(NamedTuple):
    """Full plant state plus the last step's tyre outputs and energy accumulators.

    An immutable NamedTuple rather than a frozen dataclass: it is rebuilt every 1 kHz step and a
    34-field frozen dataclass costs ~8 us to construct, a NamedTuple ~1 us. Use ``_replace``.
    """

    t_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    vy_mps: float
    yaw_rate_rps: float
    accel_x_mps2: float
    accel_y_mps2: float
    wheel_speed_rad_s: Quad
    relaxed_slip: Quad
    chamber_pressure_pa: Quad
    line_pressure_pa: tuple[float, ...]  # foot-valve pressure history, oldest first
    foot_valve_pressure_pa: float
    motor_torque_nm: float
    motor_angle_rad: float
    battery_soc: float
    battery_voltage_v: float
    battery_current_a: float
    pedal: float
    steer_rad: float
    tyre_force_x_n: Quad
    tyre_force_y_n: Quad
    normal_load_n: Quad
    pneumatic_torque_nm: Quad
    brake_work_j: float
    tyre_slip_work_j: float
    motor_shaft_work_j: float
    drag_work_j: float
    rolling_work_j: float
    battery_terminal_energy_j: float
    regen_energy_j: float


@dataclass(frozen=True)
class Sensors:
    """What the physical I/O carries to the ECUs (and the BMS frame)."""

    wheel_speed_rad_s: Quad
    chamber_pressure_pa: Quad
    foot_valve_pressure_pa: float
    accel_x_mps2: float
    accel_y_mps2: float
    yaw_rate_rps: float
    motor_angle_rad: float
    motor_speed_rad_s: float
    motor_torque_nm: float
    pedal: float
    steer_rad: float
    soc_pct: float
    pack_voltage_v: float
    pack_current_a: float
    max_charge_power_w: float
    max_discharge_power_w: float


@dataclass(frozen=True)
class Truth:
    """Ground truth for /plant/*. Attribute names of POWERTRAIN_FIELDS are all present."""

    t_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    vy_mps: float
    yaw_rate_rps: float
    wheel_speed_rad_s: Quad
    brake_torque_nm: Quad  # pneumatic + motor, braking positive
    pneumatic_torque_nm: Quad
    motor_brake_torque_nm: Quad
    chamber_pressure_pa: Quad
    slip: Quad
    tyre_force_x_n: Quad
    tyre_force_y_n: Quad
    normal_load_n: Quad
    mu_peak: Quad
    motor_torque_nm: float
    motor_speed_rad_s: float
    motor_power_w: float
    battery_soc: float
    battery_voltage_v: float
    battery_current_a: float
    battery_power_w: float
    regen_energy_j: float
    pedal: float
    steer_rad: float
    mu_peak_fl: float
    mu_peak_fr: float
    mu_peak_rl: float
    mu_peak_rr: float
    kinetic_energy_j: float
    brake_work_j: float
    tyre_slip_work_j: float
    friction_work_j: float
    motor_shaft_work_j: float
    drag_work_j: float
    rolling_work_j: float
    battery_terminal_energy_j: float


@dataclass(frozen=True)
class _Consts:
    """Per-parameter-set constants of the hot loop."""

    wheel_x: Quad
    wheel_y: Quad
    inertia: Quad
    brake_gain: Quad
    fz_static: Quad
    pt_coupling: float  # J_pt * i^2 / 4
    flow_k_choked: float  # mdot / (C_d A P_up), choked
    flow_k_sub: float  # sqrt(2 gamma / (gamma - 1) / (R T))
    p_crit: float
    exp_a: float  # 2 / gamma
    inv_gamma: float
    exp_b: float  # (gamma + 1) / gamma
    dp_per_kg: float  # gamma R T / V
    area_in: float
    area_out: float
    p_atm: float
    p_thr: float
    p_full: float
    dead_time: float
    n_sub: int
    steer_max: float
    steer_rate: float
    ratio: float
    ocv_table: tuple[float, ...]
    r_int: float
    i_chg: float
    i_dis: float
    p_chg: float
    p_dis: float
    inv_charge: float  # 1 / (3600 * capacity_ah)
    t_max: float
    p_max: float
    w_fade0: float
    w_fade1: float
    eta: float
    tau_m: float
    k_long: float  # m h / L / 2: per-wheel longitudinal transfer per m/s^2
    k_lat_f: float
    k_lat_r: float
    r: float
    veps: float
    ky: Quad  # lateral slip scale per wheel
    sigma: float
    vfade: float
    m: float
    iz: float
    k_drag: float
    f_r: float


def _consts(p: PlantParams) -> _Consts:
    return p.derived  # built once per parameter set (cached on the params object)


def build_consts(p: PlantParams) -> _Consts:
    a = p.vehicle_cg_to_front_axle_m
    b = p.vehicle_wheelbase_m - a
    bf = 0.5 * p.vehicle_track_front_m
    br = 0.5 * p.vehicle_track_rear_m
    g = p.brake_air_heat_capacity_ratio
    rt = p.brake_air_gas_constant_j_kg_k * p.brake_air_temperature_k
    fzf, fzr = p.static_axle_load_n
    m = p.vehicle_mass_kg
    hcg = p.vehicle_cg_height_m
    big_l = p.vehicle_wheelbase_m
    cd = p.brake_valve_discharge_coefficient
    return _Consts(
        wheel_x=(a, a, -b, -b),
        wheel_y=(bf, -bf, br, -br),
        inertia=(
            p.wheel_front_inertia_kg_m2,
            p.wheel_front_inertia_kg_m2,
            p.wheel_rear_inertia_kg_m2,
            p.wheel_rear_inertia_kg_m2,
        ),
        brake_gain=(
            p.brake_torque_gain_front_nm_per_pa,
            p.brake_torque_gain_front_nm_per_pa,
            p.brake_torque_gain_rear_nm_per_pa,
            p.brake_torque_gain_rear_nm_per_pa,
        ),
        fz_static=(0.5 * fzf, 0.5 * fzf, 0.5 * fzr, 0.5 * fzr),
        pt_coupling=p.motor_inertia_kg_m2 * p.driveline_ratio**2 / 4.0,
        flow_k_choked=math.sqrt(g / rt) * (2.0 / (g + 1.0)) ** ((g + 1.0) / (2.0 * (g - 1.0))),
        flow_k_sub=math.sqrt(2.0 * g / ((g - 1.0) * rt)),
        p_crit=(2.0 / (g + 1.0)) ** (g / (g - 1.0)),
        exp_a=2.0 / g,
        inv_gamma=1.0 / g,
        exp_b=(g + 1.0) / g,
        dp_per_kg=g * rt / p.brake_chamber_volume_m3,
        area_in=cd * p.brake_valve_inflate_area_m2,
        area_out=cd * p.brake_valve_exhaust_area_m2,
        p_atm=p.brake_atmospheric_pressure_abs_pa,
        p_thr=p.brake_threshold_pressure_pa,
        p_full=p.brake_full_pedal_pressure_pa,
        dead_time=p.brake_line_dead_time_s,
        n_sub=p.solver_pneumatic_substeps,
        steer_max=p.driver_steer_max_rad,
        steer_rate=p.driver_steer_rate_max_rad_s,
        ratio=p.driveline_ratio,
        ocv_table=p.battery_ocv_table_v,
        r_int=p.battery_internal_resistance_ohm,
        i_chg=p.battery_max_charge_current_a,
        i_dis=p.battery_max_discharge_current_a,
        p_chg=p.battery_max_charge_power_w,
        p_dis=p.battery_max_discharge_power_w,
        inv_charge=1.0 / (3600.0 * p.battery_capacity_ah),
        t_max=p.motor_max_torque_nm,
        p_max=p.motor_max_power_w,
        w_fade0=p.motor_regen_fade_zero_speed_rad_s,
        w_fade1=p.motor_regen_fade_full_speed_rad_s,
        eta=p.motor_efficiency,
        tau_m=p.motor_torque_time_constant_s,
        k_long=m * hcg / big_l * 0.5,
        k_lat_f=m * hcg * b / big_l / p.vehicle_track_front_m,
        k_lat_r=m * hcg * a / big_l / p.vehicle_track_rear_m,
        r=p.wheel_radius_m,
        veps=p.tyre_min_slip_speed_mps,
        ky=(
            p.tyre_lateral_slip_scale_front,
            p.tyre_lateral_slip_scale_front,
            p.tyre_lateral_slip_scale_rear,
            p.tyre_lateral_slip_scale_rear,
        ),
        sigma=p.tyre_relaxation_length_m,
        vfade=p.tyre_relaxation_fade_speed_mps,
        m=m,
        iz=p.vehicle_yaw_inertia_kg_m2,
        k_drag=0.5
        * p.vehicle_air_density_kg_m3
        * p.vehicle_drag_coefficient
        * p.vehicle_frontal_area_m2,
        f_r=p.vehicle_rolling_resistance_coefficient,
    )


def orifice_mass_flow_kg_s(
    p: PlantParams, area_m2: float, p_up_abs_pa: float, p_down_abs_pa: float
) -> float:
    """Compressible orifice mass flow (kg/s) from p_up to p_down (>= 0; 0 if p_down >= p_up).

    mdot = C_d A p_up sqrt(2 gamma / ((gamma - 1) R T) (pr^(2/gamma) - pr^((gamma+1)/gamma)))
    for pr = p_down / p_up above the critical ratio, the choked value below it. ``area_m2`` is
    the geometric area; C_d is applied here.
    """
    c = _consts(p)
    if p_down_abs_pa >= p_up_abs_pa:
        return 0.0
    return (
        p.brake_valve_discharge_coefficient
        * area_m2
        * p_up_abs_pa
        * _psi(c, p_down_abs_pa / p_up_abs_pa)
    )


def _psi(c: _Consts, pr: float) -> float:
    if pr <= c.p_crit:
        return c.flow_k_choked
    return c.flow_k_sub * math.sqrt(max(pr**c.exp_a - pr**c.exp_b, 0.0))


def ocv_v(p: PlantParams, soc: float) -> float:
    """Open-circuit voltage, linear in the table between SOC points 0, 0.1, ..., 1."""
    s = min(max(soc, 0.0), 1.0) * 10.0
    i = min(int(s), 9)
    t = p.battery_ocv_table_v
    return t[i] + (t[i + 1] - t[i]) * (s - i)


def battery_power_limits_w(p: PlantParams, soc: float) -> tuple[float, float]:
    """(max charge, max discharge) terminal power (both >= 0) from power and current limits."""
    ocv = ocv_v(p, soc)
    r = p.battery_internal_resistance_ohm
    ic = p.battery_max_charge_current_a
    idis = p.battery_max_discharge_current_a
    p_chg = min(p.battery_max_charge_power_w, (ocv + r * ic) * ic) if soc < 1.0 else 0.0
    p_dis = (
        min(p.battery_max_discharge_power_w, max((ocv - r * idis) * idis, 0.0))
        if soc > 0.0
        else 0.0
    )
    return p_chg, p_dis


def motor_torque_limits_nm(
    p: PlantParams, motor_speed_rad_s: float, soc: float
) -> tuple[float, float]:
    """(max regen magnitude, max drive magnitude) shaft torque at this speed and SOC.

    Envelope T_max below base speed, P_max / |omega| above; regen scaled by the low-speed fade;
    both further limited so the terminal power stays within the battery's limits.
    """
    w = abs(motor_speed_rad_s)
    t_env = p.motor_max_torque_nm
    if w * t_env > p.motor_max_power_w:
        t_env = p.motor_max_power_w / w
    w0 = p.motor_regen_fade_zero_speed_rad_s
    w1 = p.motor_regen_fade_full_speed_rad_s
    fade = 0.0 if w <= w0 else (1.0 if w >= w1 else (w - w0) / (w1 - w0))
    t_regen = t_env * fade
    t_drive = t_env
    p_chg, p_dis = battery_power_limits_w(p, soc)
    eta = p.motor_efficiency
    if w > 0.0:
        t_regen = min(t_regen, p_chg / (eta * w))
        t_drive = min(t_drive, p_dis * eta / w)
    return t_regen, t_drive


def initial_state(p: PlantParams, initial_speed_mps: float, soc: float) -> PlantState:
    """The bus rolling straight at ``initial_speed_mps`` (>= 0), brakes released."""
    if not (math.isfinite(initial_speed_mps) and initial_speed_mps >= 0.0):
        raise ValueError(f"initial_speed_mps must be finite and >= 0, got {initial_speed_mps!r}")
    if not (math.isfinite(soc) and 0.0 <= soc <= 1.0):
        raise ValueError(f"soc must be within 0..1, got {soc!r}")
    w = initial_speed_mps / p.wheel_radius_m
    zero: Quad = (0.0, 0.0, 0.0, 0.0)
    return PlantState(
        t_s=0.0,
        x_m=0.0,
        y_m=0.0,
        yaw_rad=0.0,
        vx_mps=float(initial_speed_mps),
        vy_mps=0.0,
        yaw_rate_rps=0.0,
        accel_x_mps2=0.0,
        accel_y_mps2=0.0,
        wheel_speed_rad_s=(w, w, w, w),
        relaxed_slip=zero,
        chamber_pressure_pa=zero,
        line_pressure_pa=(),
        foot_valve_pressure_pa=0.0,
        motor_torque_nm=0.0,
        motor_angle_rad=0.0,
        battery_soc=float(soc),
        battery_voltage_v=ocv_v(p, soc),
        battery_current_a=0.0,
        pedal=0.0,
        steer_rad=0.0,
        tyre_force_x_n=zero,
        tyre_force_y_n=zero,
        normal_load_n=_consts(p).fz_static,
        pneumatic_torque_nm=zero,
        brake_work_j=0.0,
        tyre_slip_work_j=0.0,
        motor_shaft_work_j=0.0,
        drag_work_j=0.0,
        rolling_work_j=0.0,
        battery_terminal_energy_j=0.0,
        regen_energy_j=0.0,
    )


def step(s: PlantState, u: PlantInputs, p: PlantParams, road: Road, dt_s: float) -> PlantState:
    """Advance the plant by one fixed step ``dt_s`` (1 ms nominal). Pure and deterministic.

    Written for speed (<= 40 us at 1 kHz is the budget): plain floats, conditionals instead of
    the (slow, in CPython 3.11) multi-argument min/max, constants precomputed per parameter set.
    """
    c = p.derived
    dt = dt_s
    isfinite = math.isfinite
    if not (
        isfinite(u.motor_torque_cmd_nm) and isfinite(u.pedal) and isfinite(u.steer_rad) and dt > 0.0
    ):
        raise ValueError(f"non-finite plant input or step: {u!r}, dt_s={dt_s!r}")
    sqrt = math.sqrt

    # --- steering system (rate limited) and foot valve with the line dead time
    smax = c.steer_max
    target = u.steer_rad
    target = smax if target > smax else (-smax if target < -smax else target)
    dmax = c.steer_rate * dt
    ds = target - s.steer_rad
    steer = s.steer_rad + (dmax if ds > dmax else (-dmax if ds < -dmax else ds))
    pedal = u.pedal
    pedal = 1.0 if pedal > 1.0 else (0.0 if pedal < 0.0 else pedal)
    p_fv = pedal * c.p_full
    n_delay = int(c.dead_time / dt + 0.5)
    line = s.line_pressure_pa
    if n_delay == 0:
        supply = p_fv
        new_line: tuple[float, ...] = ()
    else:
        if len(line) != n_delay:
            line = (s.foot_valve_pressure_pa,) * n_delay
        supply = line[0]
        new_line = (*line[1:], p_fv)

    # --- pneumatic chambers (absolute pressures inside)
    p_atm = c.p_atm
    sup_abs = supply + p_atm
    n_sub = c.n_sub
    k_dp = c.dp_per_kg * dt / n_sub
    p_crit = c.p_crit
    k_ch = c.flow_k_choked
    k_sub = c.flow_k_sub
    ea = c.inv_gamma
    p_thr = c.p_thr
    kb = c.brake_gain
    pres = []
    tcap = []
    for i in range(4):
        pc = s.chamber_pressure_pa[i] + p_atm
        cmd = u.valve_cmd[i]
        if cmd in (INFLATE, EXHAUST):
            if cmd == INFLATE:
                tgt = sup_abs
                ka = k_dp * c.area_in
            else:
                tgt = p_atm
                ka = k_dp * c.area_out
            for _ in range(n_sub):
                if pc == tgt:
                    break
                if tgt > pc:
                    pr = pc / tgt
                    if pr <= p_crit:
                        psi = k_ch
                    else:
                        q = pr**ea  # pr^(1/gamma): pr^(2/gamma) - pr^((gamma+1)/gamma)
                        d = q * (q - pr)
                        psi = k_sub * sqrt(d) if d > 0.0 else 0.0
                    pc += ka * tgt * psi
                    if pc > tgt:
                        pc = tgt
                else:
                    pr = tgt / pc
                    if pr <= p_crit:
                        psi = k_ch
                    else:
                        q = pr**ea  # pr^(1/gamma): pr^(2/gamma) - pr^((gamma+1)/gamma)
                        d = q * (q - pr)
                        psi = k_sub * sqrt(d) if d > 0.0 else 0.0
                    pc -= ka * pc * psi
                    if pc < tgt:
                        pc = tgt
        elif cmd != HOLD:
            raise ValueError(f"valve_cmd[{i}] = {cmd!r}: must be +1 inflate, 0 hold, -1 exhaust")
        pg = pc - p_atm
        pres.append(pg)
        tcap.append(kb[i] * (pg - p_thr) if pg > p_thr else 0.0)

    # --- battery limits and motor: envelope, first-order lag, envelope again
    ratio = c.ratio
    om = s.wheel_speed_rad_s
    om0, om1, om2, om3 = om
    w_m = ratio * 0.5 * (om2 + om3)
    soc = s.battery_soc
    sx = (1.0 if soc > 1.0 else (0.0 if soc < 0.0 else soc)) * 10.0
    k = int(sx)
    if k > 9:
        k = 9
    tab = c.ocv_table
    ocv = tab[k] + (tab[k + 1] - tab[k]) * (sx - k)
    rin = c.r_int
    if soc < 1.0:
        p_chg = (ocv + rin * c.i_chg) * c.i_chg
        if p_chg > c.p_chg:
            p_chg = c.p_chg
    else:
        p_chg = 0.0
    if soc > 0.0:
        p_dis = (ocv - rin * c.i_dis) * c.i_dis
        if p_dis > c.p_dis:
            p_dis = c.p_dis
        if p_dis < 0.0:
            p_dis = 0.0
    else:
        p_dis = 0.0
    aw = w_m if w_m >= 0.0 else -w_m
    t_env = c.t_max
    if aw * t_env > c.p_max:
        t_env = c.p_max / aw
    if aw <= c.w_fade0:
        t_regen = 0.0
    elif aw >= c.w_fade1:
        t_regen = t_env
    else:
        t_regen = t_env * (aw - c.w_fade0) / (c.w_fade1 - c.w_fade0)
    t_drive = t_env
    eta = c.eta
    if aw > 0.0:
        lim = p_chg / (eta * aw)
        if lim < t_regen:
            t_regen = lim
        lim = p_dis * eta / aw
        if lim < t_drive:
            t_drive = lim
    if w_m >= 0.0:
        lo = -t_regen
        hi = t_drive
    else:
        lo = -t_drive
        hi = t_regen
    t_cmd = u.motor_torque_cmd_nm
    t_cmd = hi if t_cmd > hi else (lo if t_cmd < lo else t_cmd)
    alpha = dt / c.tau_m
    tm = s.motor_torque_nm
    tm += (t_cmd - tm) * (alpha if alpha < 1.0 else 1.0)
    tm = hi if tm > hi else (lo if tm < lo else tm)

    # --- normal loads (quasi-static transfer from last step's accelerations)
    dlong = c.k_long * s.accel_x_mps2
    ay = s.accel_y_mps2
    dlat_f = c.k_lat_f * ay
    dlat_r = c.k_lat_r * ay
    fzs = c.fz_static
    f0 = fzs[0] - dlong - dlat_f
    f1 = fzs[1] - dlong + dlat_f
    f2 = fzs[2] + dlong - dlat_r
    f3 = fzs[3] + dlong + dlat_r
    fz = (
        f0 if f0 > 0.0 else 0.0,
        f1 if f1 > 0.0 else 0.0,
        f2 if f2 > 0.0 else 0.0,
        f3 if f3 > 0.0 else 0.0,
    )

    # --- tyres at the old state
    vx = s.vx_mps
    vy = s.vy_mps
    yr = s.yaw_rate_rps
    psi_yaw = s.yaw_rad
    cd_ = math.cos(steer)
    sd_ = math.sin(steer)
    r = c.r
    r2 = r * r
    veps = c.veps
    kyw = c.ky
    sigma = c.sigma
    vfade = c.vfade
    wx = c.wheel_x
    wy = c.wheel_y
    lam_r = s.relaxed_slip
    exp = math.exp
    # road: each wheel sees the surface under its contact patch (Road.surface_at, inlined)
    road_kind = road.kind
    uniform = road_kind == "uniform"
    split = road_kind == "split"
    sa = road.a.burckhardt
    sb = road.b.burckhardt
    sc1, sc2, sc3, sc12, smu1 = sa
    if not uniform:
        cpsi = math.cos(psi_yaw)
        spsi = math.sin(psi_yaw)
        x0 = s.x_m
        y0 = s.y_m
        at_m = road.at_m
    fxb = []  # braking-positive longitudinal force (before the implicit corrections)
    fyw = []  # lateral force opposing the lateral slip
    dmp = []  # d(r F_xb)/d(-omega) >= 0 (implicit damping of the wheel)
    kvx = []  # d F_xb / d v_x >= 0 (implicit damping of the body)
    lam_pred = []
    relax_a = []
    dens = []
    for i, xi, yi, wi, lri, fzi, ky in zip(_WHEEL_INDEX, wx, wy, om, lam_r, fz, kyw, strict=True):
        vxi = vx - yr * yi
        vyi = vy + yr * xi
        if i < 2:
            vl = vxi * cd_ + vyi * sd_
            vt = vyi * cd_ - vxi * sd_
        else:
            vl = vxi
            vt = vyi
        wr = wi * r
        avl = vl if vl >= 0.0 else -vl
        awr = wr if wr >= 0.0 else -wr
        den = avl if avl > awr else awr
        if den < veps:
            den = veps
        dens.append(den)
        lam = (vl - wr) / den
        # d lambda / d v_x (for the implicit body update)
        dlv = wr / (vl * den) if (den == avl and avl > 0.0) else 1.0 / den
        if sigma > 0.0:
            # the lag fades out towards standstill, where a stored slip would push the bus
            ai = dt * avl / sigma
            if avl < vfade:
                ai += 1.0 - avl / vfade
            if ai > 1.0:
                ai = 1.0
            lam = lri + ai * (lam - lri)
        else:
            ai = 1.0
        relax_a.append(ai)
        lam_pred.append(lam)
        # lateral slip: scaled (cornering stiffness of a rolling truck tyre), the scale blending
        # to 1 as the wheel locks so that a sliding tyre's force opposes its sliding velocity
        alam = lam if lam >= 0.0 else -lam
        sy = (ky + (1.0 - ky) * (alam if alam < 1.0 else 1.0)) * vt / (avl if avl > veps else veps)
        if not uniform:
            if split:
                sf = sa if y0 + xi * spsi + yi * cpsi >= 0.0 else sb
            else:
                sf = sa if x0 + xi * cpsi - yi * spsi < at_m else sb
            sc1, sc2, sc3, sc12, smu1 = sf
        sres = sqrt(lam * lam + sy * sy)
        if sres > 1e-9:
            if sres < 1.0:
                e = exp(-sc2 * sres)
                mu = sc1 * (1.0 - e) - sc3 * sres
                dmu = sc12 * e - sc3
                if dmu < 0.0:
                    dmu = 0.0
            else:
                mu = smu1
                dmu = 0.0
            fres = mu * fzi / sres
            fxb.append(fres * lam)
            fyw.append(fres * sy)
            cx = lam / sres
            cy = sy / sres
            dfx = fzi * (dmu * cx * cx + mu / sres * cy * cy)
        else:
            fxb.append(0.0)
            fyw.append(0.0)
            dfx = fzi * (sc12 - sc3)
        dfx *= ai
        dmp.append(dfx * r2 / den)
        kvx.append(dfx * dlv)

    # --- wheel spin: fronts independent (implicit Coulomb brake), rears coupled through the
    # differential and the motor inertia
    inertia = c.inertia
    jeff = inertia[0] + dt * dmp[0]
    tau = r * fxb[0]
    wf = om0 + dt * tau / jeff
    db = dt * tcap[0] / jeff
    n0 = wf - db if wf > db else (wf + db if wf < -db else 0.0)
    tb0 = jeff * (wf - n0) / dt
    jeff = inertia[1] + dt * dmp[1]
    tau = r * fxb[1]
    wf = om1 + dt * tau / jeff
    db = dt * tcap[1] / jeff
    n1 = wf - db if wf > db else (wf + db if wf < -db else 0.0)
    tb1 = jeff * (wf - n1) / dt
    cc = c.pt_coupling
    m11 = inertia[2] + cc + dt * dmp[2]
    m22 = inertia[3] + cc + dt * dmp[3]
    td = 0.5 * ratio * tm
    tau_l = td + r * fxb[2]
    tau_r = td + r * fxb[3]
    det = m11 * m22 - cc * cc
    fl_ = dt * tau_l
    fr_ = dt * tau_r
    wl_f = om2 + (m22 * fl_ - cc * fr_) / det
    wr_f = om3 + (m11 * fr_ - cc * fl_) / det
    sl = 1.0 if wl_f > 0.0 else (-1.0 if wl_f < 0.0 else 0.0)
    sr = 1.0 if wr_f > 0.0 else (-1.0 if wr_f < 0.0 else 0.0)
    bl = dt * (tau_l - sl * tcap[2])
    br_ = dt * (tau_r - sr * tcap[3])
    dwl = (m22 * bl - cc * br_) / det
    dwr = (m11 * br_ - cc * bl) / det
    stuck_l = sl == 0.0 or (om2 + dwl) * sl < 0.0
    stuck_r = sr == 0.0 or (om3 + dwr) * sr < 0.0
    if stuck_l and stuck_r:
        dwl = -om2
        dwr = -om3
    elif stuck_l:
        dwl = -om2
        dwr = (br_ - cc * dwl) / m22
        if (om3 + dwr) * sr < 0.0:
            dwr = -om3
    elif stuck_r:
        dwr = -om3
        dwl = (bl - cc * dwr) / m11
        if (om2 + dwl) * sl < 0.0:
            dwl = -om2
    n2 = om2 + dwl
    n3 = om3 + dwr
    # brake torque actually applied (braking positive), from each wheel's equation
    tb2 = tau_l - (m11 * dwl + cc * dwr) / dt
    tb3 = tau_r - (cc * dwl + m22 * dwr) / dt
    om_new = (n0, n1, n2, n3)

    # --- applied wheel-side tyre forces (linearised in omega), relaxation states
    fxw = []
    lam_new = []
    kc = 0.0
    sfx0 = 0.0
    for i in range(4):
        dw = om_new[i] - om[i]
        f = fxb[i] - dmp[i] * dw / r
        fxw.append(f)
        lr = lam_pred[i] - relax_a[i] * r * dw / dens[i]
        lam_new.append(1.0 if lr > 1.0 else (-1.0 if lr < -1.0 else lr))
        if i < 2:
            kc += kvx[i] * cd_
            sfx0 += fyw[i] * sd_ - f * cd_
        else:
            kc += kvx[i]
            sfx0 -= f

    # --- body: tyre forces linearised in v_x (implicit: a braked bus comes to rest without
    # oscillating), resistances as Coulomb friction that cannot reverse the motion
    m = c.m
    drag = c.k_drag * vx * vx
    roll = c.f_r * (fz[0] + fz[1] + fz[2] + fz[3])
    res = drag + roll
    m_eff = m + dt * kc
    vx_t = vx + dt * (sfx0 + m * vy * yr) / m_eff
    dres = dt * res / m_eff
    vx1 = vx_t - dres if vx_t > dres else (vx_t + dres if vx_t < -dres else 0.0)
    dvx = vx1 - vx
    fxa = []
    sfx = 0.0
    sfy = 0.0
    mz = 0.0
    for i, fw, kv, ft, xi, yi in zip(_WHEEL_INDEX, fxw, kvx, fyw, wx, wy, strict=True):
        f = fw + kv * dvx
        fxa.append(f)
        if i < 2:
            bx = ft * sd_ - f * cd_
            by = -f * sd_ - ft * cd_
        else:
            bx = -f
            by = -ft
        sfx += bx
        sfy += by
        mz += xi * by - yi * bx
    res_app = sfx + m * vy * yr - m * dvx / dt  # resistance force actually applied (against +x)
    vy1 = vy + dt * (sfy / m - vx * yr)
    yr1 = yr + dt * mz / c.iz
    vxm = 0.5 * (vx + vx1)
    vym = 0.5 * (vy + vy1)
    yrm = 0.5 * (yr + yr1)
    yaw1 = psi_yaw + dt * yrm
    ym = psi_yaw + 0.5 * dt * yrm
    cm = math.cos(ym)
    sm = math.sin(ym)
    x1 = s.x_m + dt * (vxm * cm - vym * sm)
    y1 = s.y_m + dt * (vxm * sm + vym * cm)

    # --- energy accounting (mid-step velocities close the discrete balance)
    m0 = 0.5 * (om0 + n0)
    m1 = 0.5 * (om1 + n1)
    m2 = 0.5 * (om2 + n2)
    m3 = 0.5 * (om3 + n3)
    w_brake = tb0 * m0 + tb1 * m1 + tb2 * m2 + tb3 * m3
    # tyre power into the body at the contact patches: sum F_i . (v + omega x p_i)
    # = sfx vxm + sfy vym + mz yrm; into the wheels: r F_xw omega
    w_slip = -r * (fxw[0] * m0 + fxw[1] * m1 + fxw[2] * m2 + fxw[3] * m3)
    w_slip -= sfx * vxm + sfy * vym + mz * yrm
    w_m_mid = ratio * 0.5 * (m2 + m3)
    p_shaft = tm * w_m_mid
    if res > 0.0:
        drag_app = res_app * drag / res
        roll_app = res_app - drag_app
    else:
        drag_app = roll_app = 0.0

    # --- battery (terminal power within the limits computed above)
    p_el = p_shaft / eta if p_shaft > 0.0 else p_shaft * eta
    p_el = p_dis if p_el > p_dis else (-p_chg if p_el < -p_chg else p_el)
    disc = ocv * ocv - 4.0 * rin * p_el
    cur = 2.0 * p_el / (ocv + (sqrt(disc) if disc > 0.0 else 0.0))
    volt = ocv - rin * cur
    soc1 = soc - cur * dt * c.inv_charge
    soc1 = 1.0 if soc1 > 1.0 else (0.0 if soc1 < 0.0 else soc1)
    p_term = volt * cur

    return _new_state(
        PlantState,
        (
            s.t_s + dt,
            x1,
            y1,
            yaw1,
            vx1,
            vy1,
            yr1,
            (sfx - res_app) / m,
            sfy / m,
            om_new,
            tuple(lam_new),
            tuple(pres),
            new_line,
            p_fv,
            tm,
            s.motor_angle_rad + dt * w_m_mid,
            soc1,
            volt,
            cur,
            pedal,
            steer,
            tuple(fxa),
            tuple(fyw),
            fz,
            (tb0, tb1, tb2, tb3),
            s.brake_work_j + dt * w_brake,
            s.tyre_slip_work_j + dt * w_slip,
            s.motor_shaft_work_j + dt * p_shaft,
            s.drag_work_j + dt * drag_app * vxm,
            s.rolling_work_j + dt * roll_app * vxm,
            s.battery_terminal_energy_j + dt * p_term,
            s.regen_energy_j + (-dt * p_term if p_term < 0.0 else 0.0),
        ),
    )


def advance(
    s: PlantState, u: PlantInputs, p: PlantParams, road: Road, duration_s: float, dt_s: float
) -> PlantState:
    """``round(duration_s / dt_s)`` steps with the same inputs."""
    for _ in range(round(duration_s / dt_s)):
        s = step(s, u, p, road, dt_s)
    return s


def sense(s: PlantState, p: PlantParams, road: Road) -> Sensors:
    """Sensor values of the physical I/O (ideal sensors; quantisation is the wire's job)."""
    w_m = p.driveline_ratio * 0.5 * (s.wheel_speed_rad_s[2] + s.wheel_speed_rad_s[3])
    p_chg, p_dis = battery_power_limits_w(p, s.battery_soc)
    return Sensors(
        wheel_speed_rad_s=s.wheel_speed_rad_s,
        chamber_pressure_pa=s.chamber_pressure_pa,
        foot_valve_pressure_pa=s.foot_valve_pressure_pa,
        accel_x_mps2=s.accel_x_mps2,
        accel_y_mps2=s.accel_y_mps2,
        yaw_rate_rps=s.yaw_rate_rps,
        motor_angle_rad=s.motor_angle_rad,
        motor_speed_rad_s=w_m,
        motor_torque_nm=s.motor_torque_nm,
        pedal=s.pedal,
        steer_rad=s.steer_rad,
        soc_pct=100.0 * s.battery_soc,
        pack_voltage_v=s.battery_voltage_v,
        pack_current_a=s.battery_current_a,
        max_charge_power_w=p_chg,
        max_discharge_power_w=p_dis,
    )


def kinetic_energy_j(s: PlantState, p: PlantParams) -> float:
    """Translational + yaw + wheel spin + motor rotor kinetic energy."""
    om = s.wheel_speed_rad_s
    w_m = p.driveline_ratio * 0.5 * (om[2] + om[3])
    return 0.5 * (
        p.vehicle_mass_kg * (s.vx_mps**2 + s.vy_mps**2)
        + p.vehicle_yaw_inertia_kg_m2 * s.yaw_rate_rps**2
        + p.wheel_front_inertia_kg_m2 * (om[0] ** 2 + om[1] ** 2)
        + p.wheel_rear_inertia_kg_m2 * (om[2] ** 2 + om[3] ** 2)
        + p.motor_inertia_kg_m2 * w_m**2
    )


def kinematic_slip(s: PlantState, p: PlantParams) -> Quad:
    """Longitudinal slip of each wheel from the state's body and wheel speeds (braking positive)."""
    c = p.derived
    cd_ = math.cos(s.steer_rad)
    sd_ = math.sin(s.steer_rad)
    r = c.r
    veps = c.veps
    out = []
    for i in range(4):
        vxi = s.vx_mps - s.yaw_rate_rps * c.wheel_y[i]
        vyi = s.vy_mps + s.yaw_rate_rps * c.wheel_x[i]
        vl = vxi * cd_ + vyi * sd_ if i < 2 else vxi
        wr = s.wheel_speed_rad_s[i] * r
        out.append((vl - wr) / max(abs(vl), abs(wr), veps))
    return (out[0], out[1], out[2], out[3])


def truth(s: PlantState, p: PlantParams, road: Road) -> Truth:
    """Ground truth for /plant/odom, /plant/wheels, /plant/tyres, /plant/brakes, /plant/powertrain."""
    c = _consts(p)
    om = s.wheel_speed_rad_s
    w_m = p.driveline_ratio * 0.5 * (om[2] + om[3])
    cpsi = math.cos(s.yaw_rad)
    spsi = math.sin(s.yaw_rad)
    mu = tuple(
        road.surface_at(
            s.x_m + c.wheel_x[i] * cpsi - c.wheel_y[i] * spsi,
            s.y_m + c.wheel_x[i] * spsi + c.wheel_y[i] * cpsi,
        ).mu_peak
        for i in range(4)
    )
    tm_wheel = -0.5 * p.driveline_ratio * s.motor_torque_nm
    motor_brake = (0.0, 0.0, tm_wheel, tm_wheel)
    pn = s.pneumatic_torque_nm
    return Truth(
        t_s=s.t_s,
        x_m=s.x_m,
        y_m=s.y_m,
        yaw_rad=s.yaw_rad,
        vx_mps=s.vx_mps,
        vy_mps=s.vy_mps,
        yaw_rate_rps=s.yaw_rate_rps,
        wheel_speed_rad_s=om,
        brake_torque_nm=(pn[0], pn[1], pn[2] + tm_wheel, pn[3] + tm_wheel),
        pneumatic_torque_nm=pn,
        motor_brake_torque_nm=motor_brake,
        chamber_pressure_pa=s.chamber_pressure_pa,
        slip=kinematic_slip(s, p),
        tyre_force_x_n=s.tyre_force_x_n,
        tyre_force_y_n=s.tyre_force_y_n,
        normal_load_n=s.normal_load_n,
        mu_peak=mu,
        motor_torque_nm=s.motor_torque_nm,
        motor_speed_rad_s=w_m,
        motor_power_w=s.motor_torque_nm * w_m,
        battery_soc=s.battery_soc,
        battery_voltage_v=s.battery_voltage_v,
        battery_current_a=s.battery_current_a,
        battery_power_w=s.battery_voltage_v * s.battery_current_a,
        regen_energy_j=s.regen_energy_j,
        pedal=s.pedal,
        steer_rad=s.steer_rad,
        mu_peak_fl=mu[0],
        mu_peak_fr=mu[1],
        mu_peak_rl=mu[2],
        mu_peak_rr=mu[3],
        kinetic_energy_j=kinetic_energy_j(s, p),
        brake_work_j=s.brake_work_j,
        tyre_slip_work_j=s.tyre_slip_work_j,
        friction_work_j=s.brake_work_j + s.tyre_slip_work_j,
        motor_shaft_work_j=s.motor_shaft_work_j,
        drag_work_j=s.drag_work_j,
        rolling_work_j=s.rolling_work_j,
        battery_terminal_energy_j=s.battery_terminal_energy_j,
    )
