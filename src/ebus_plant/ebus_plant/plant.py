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
  DESIGN's definition in braking and stays bounded in drive and at standstill), lateral slip
  s_y = k_y * v_y / max(|v_x|, v_eps); combined slip by the Burckhardt / Kiencke-Nielsen resultant
  slip s = hypot(lambda, s_y): |F| = mu(s) F_z shared in proportion lambda : s_y (a friction
  circle in slip space, which saturates the lateral force and makes a locked wheel's force oppose
  its sliding); optional longitudinal relaxation length sigma (d lambda_r/dt = v / sigma *
  (lambda - lambda_r));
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
are gauge. Wheel order (fl, fr, rl, rr) = ebus_msgs_py.topics.WHEELS (tests check it; topics.py
imports rclpy, so pure code cannot import it). Valve commands: +1 inflate, 0 hold, -1 exhaust
(= VALVE_INFLATE, VALVE_HOLD, VALVE_EXHAUST).

Energy (all J, accumulated by ``step`` with mid-step velocities so that the discrete balance
closes): kinetic energy lost = brake_work + tyre_slip_work + drag_work + rolling_work
- motor_shaft_work (shaft work positive when the motor drives).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from .params import PlantParams
from .road import Road

Quad = tuple[float, float, float, float]

INFLATE, HOLD, EXHAUST = 1, 0, -1


@dataclass(frozen=True)
class PlantInputs:
    """Actuator and driver inputs held over one step.

    valve_cmd: per wheel +1 inflate, 0 hold, -1 exhaust. motor_torque_cmd_nm: shaft, + drives.
    pedal: 0..1 brake pedal travel (sets the foot-valve pressure). steer_rad: road-wheel angle
    demand (+ left); the steering system follows it at a limited rate.
    """

    valve_cmd: tuple[int, int, int, int] = (INFLATE, INFLATE, INFLATE, INFLATE)
    motor_torque_cmd_nm: float = 0.0
    pedal: float = 0.0
    steer_rad: float = 0.0


@dataclass(frozen=True)
class PlantState:
    """Full plant state plus the last step's tyre outputs and energy accumulators."""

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
    slip: Quad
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
    exp_b: float  # (gamma + 1) / gamma
    dp_per_kg: float  # gamma R T / V
    area_in: float
    area_out: float


@lru_cache(maxsize=32)
def _consts(p: PlantParams) -> _Consts:
    a = p.vehicle_cg_to_front_axle_m
    b = p.vehicle_wheelbase_m - a
    bf = 0.5 * p.vehicle_track_front_m
    br = 0.5 * p.vehicle_track_rear_m
    g = p.brake_air_heat_capacity_ratio
    rt = p.brake_air_gas_constant_j_kg_k * p.brake_air_temperature_k
    fzf, fzr = p.static_axle_load_n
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
        exp_b=(g + 1.0) / g,
        dp_per_kg=g * rt / p.brake_chamber_volume_m3,
        area_in=cd * p.brake_valve_inflate_area_m2,
        area_out=cd * p.brake_valve_exhaust_area_m2,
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
        slip=zero,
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
    """Advance the plant by one fixed step ``dt_s`` (1 ms nominal). Pure and deterministic."""
    c = _consts(p)
    dt = dt_s
    exp = math.exp
    sqrt = math.sqrt
    cos = math.cos
    sin = math.sin

    # --- steering system (rate limited) and foot valve with the line dead time
    smax = p.driver_steer_max_rad
    target = min(max(u.steer_rad, -smax), smax)
    dmax = p.driver_steer_rate_max_rad_s * dt
    steer = s.steer_rad + min(max(target - s.steer_rad, -dmax), dmax)
    pedal = min(max(u.pedal, 0.0), 1.0)
    p_fv = pedal * p.brake_full_pedal_pressure_pa
    n_delay = round(p.brake_line_dead_time_s / dt)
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
    p_atm = p.brake_atmospheric_pressure_abs_pa
    sup_abs = supply + p_atm
    n_sub = p.solver_pneumatic_substeps
    h = dt / n_sub
    k_dp = c.dp_per_kg * h
    p_crit = c.p_crit
    k_ch = c.flow_k_choked
    k_sub = c.flow_k_sub
    ea = c.exp_a
    eb = c.exp_b
    pres = []
    for i in range(4):
        pc = s.chamber_pressure_pa[i] + p_atm
        cmd = u.valve_cmd[i]
        if cmd == INFLATE:
            tgt = sup_abs
            area = c.area_in
        elif cmd == EXHAUST:
            tgt = p_atm
            area = c.area_out
        else:
            pres.append(pc - p_atm)
            continue
        for _ in range(n_sub):
            if pc == tgt:
                break
            if tgt > pc:
                pr = pc / tgt
                psi = k_ch if pr <= p_crit else k_sub * sqrt(max(pr**ea - pr**eb, 0.0))
                pc = min(pc + k_dp * area * tgt * psi, tgt)
            else:
                pr = tgt / pc
                psi = k_ch if pr <= p_crit else k_sub * sqrt(max(pr**ea - pr**eb, 0.0))
                pc = max(pc - k_dp * area * pc * psi, tgt)
        pres.append(pc - p_atm)
    p_thr = p.brake_threshold_pressure_pa
    kb = c.brake_gain
    tcap = [kb[i] * (pres[i] - p_thr) if pres[i] > p_thr else 0.0 for i in range(4)]

    # --- motor: envelope, first-order lag, envelope again
    ratio = p.driveline_ratio
    om = s.wheel_speed_rad_s
    w_m = ratio * 0.5 * (om[2] + om[3])
    soc = s.battery_soc
    t_regen, t_drive = motor_torque_limits_nm(p, w_m, soc)
    lo, hi = (-t_regen, t_drive) if w_m >= 0.0 else (-t_drive, t_regen)
    t_cmd = min(max(u.motor_torque_cmd_nm, lo), hi)
    alpha = dt / p.motor_torque_time_constant_s
    tm = s.motor_torque_nm
    tm = tm + (t_cmd - tm) * (alpha if alpha < 1.0 else 1.0)
    tm = min(max(tm, lo), hi)

    # --- normal loads (quasi-static transfer from last step's accelerations)
    m = p.vehicle_mass_kg
    hcg = p.vehicle_cg_height_m
    big_l = p.vehicle_wheelbase_m
    a_cg = p.vehicle_cg_to_front_axle_m
    dlong = m * s.accel_x_mps2 * hcg / big_l * 0.5
    mayh = m * s.accel_y_mps2 * hcg
    dlat_f = mayh * (big_l - a_cg) / big_l / p.vehicle_track_front_m
    dlat_r = mayh * a_cg / big_l / p.vehicle_track_rear_m
    fzs = c.fz_static
    fz = (
        max(fzs[0] - dlong - dlat_f, 0.0),
        max(fzs[1] - dlong + dlat_f, 0.0),
        max(fzs[2] + dlong - dlat_r, 0.0),
        max(fzs[3] + dlong + dlat_r, 0.0),
    )

    # --- tyres at the old state
    vx = s.vx_mps
    vy = s.vy_mps
    yr = s.yaw_rate_rps
    psi_yaw = s.yaw_rad
    cpsi = cos(psi_yaw)
    spsi = sin(psi_yaw)
    cd_ = cos(steer)
    sd_ = sin(steer)
    r = p.wheel_radius_m
    veps = p.tyre_min_slip_speed_mps
    ky = p.tyre_lateral_slip_scale
    sigma = p.tyre_relaxation_length_m
    wx = c.wheel_x
    wy = c.wheel_y
    lam_r = s.relaxed_slip
    fxb = [0.0] * 4  # braking-positive longitudinal force
    fyw = [0.0] * 4  # lateral force opposing the lateral slip
    dmp = [0.0] * 4  # d(r F_xb)/d(-omega) >= 0 (implicit damping)
    lam_pred = [0.0] * 4
    relax_a = [1.0] * 4
    dens = [1.0] * 4
    vlong = [0.0] * 4
    dlv = [0.0] * 4
    kvx = [0.0] * 4  # d F_xb / d v_x >= 0
    vfade = p.tyre_relaxation_fade_speed_mps
    x0 = s.x_m
    y0 = s.y_m
    uniform = road.kind == "uniform"
    surf_u = road.a
    for i in range(4):
        xi = wx[i]
        yi = wy[i]
        vxi = vx - yr * yi
        vyi = vy + yr * xi
        if i < 2:
            vl = vxi * cd_ + vyi * sd_
            vt = -vxi * sd_ + vyi * cd_
        else:
            vl = vxi
            vt = vyi
        vlong[i] = vl
        wr = om[i] * r
        avl = abs(vl)
        den = max(avl, abs(wr), veps)
        dens[i] = den
        lam = (vl - wr) / den
        # d lambda / d v_x (for the implicit body update)
        dlv[i] = ((wr / vl) / den if den == avl else 1.0 / den) if avl > 0.0 else 1.0 / den
        if sigma > 0.0:
            # the lag fades out towards standstill, where a stored slip would push the bus
            ai = dt * avl / sigma + (1.0 - avl / vfade if avl < vfade else 0.0)
            if ai > 1.0:
                ai = 1.0
            relax_a[i] = ai
            lam = lam_r[i] + ai * (lam - lam_r[i])
        else:
            ai = 1.0
        lam_pred[i] = lam
        sy = ky * vt / max(avl, veps)
        sf = (
            surf_u
            if uniform
            else road.surface_at(x0 + xi * cpsi - yi * spsi, y0 + xi * spsi + yi * cpsi)
        )
        fzi = fz[i]
        sres = sqrt(lam * lam + sy * sy)
        if sres > 1e-9:
            sc = sres if sres < 1.0 else 1.0
            e = exp(-sf.c2 * sc)
            mu = sf.c1 * (1.0 - e) - sf.c3 * sc
            dmu = sf.c1 * sf.c2 * e - sf.c3 if sres < 1.0 else 0.0
            if dmu < 0.0:
                dmu = 0.0
            fres = mu * fzi / sres
            fxb[i] = fres * lam
            fyw[i] = fres * sy
            cx = lam / sres
            cy = sy / sres
            dfx = fzi * (dmu * cx * cx + mu / sres * cy * cy)
        else:
            dfx = fzi * (sf.c1 * sf.c2 - sf.c3)
        dmp[i] = dfx * ai * r * r / den
        kvx[i] = dfx * ai * dlv[i]

    # --- wheel spin: fronts independent, rears coupled through the differential
    inertia = c.inertia
    om_new = [0.0] * 4
    tb_app = [0.0] * 4
    for i in (0, 1):
        jeff = inertia[i] + dt * dmp[i]
        tau = r * fxb[i]
        wf = om[i] + dt * tau / jeff
        db = dt * tcap[i] / jeff
        if wf > db:
            w1 = wf - db
        elif wf < -db:
            w1 = wf + db
        else:
            w1 = 0.0
        om_new[i] = w1
        tb_app[i] = jeff * (wf - w1) / dt
    cc = c.pt_coupling
    m11 = inertia[2] + cc + dt * dmp[2]
    m22 = inertia[3] + cc + dt * dmp[3]
    td = 0.5 * ratio * tm
    tau_l = td + r * fxb[2]
    tau_r = td + r * fxb[3]
    det = m11 * m22 - cc * cc
    # free motion
    fl_ = dt * tau_l
    fr_ = dt * tau_r
    dwl = (m22 * fl_ - cc * fr_) / det
    dwr = (m11 * fr_ - cc * fl_) / det
    sl = 1.0 if om[2] + dwl > 0.0 else (-1.0 if om[2] + dwl < 0.0 else 0.0)
    sr = 1.0 if om[3] + dwr > 0.0 else (-1.0 if om[3] + dwr < 0.0 else 0.0)
    bl = dt * (tau_l - sl * tcap[2])
    br_ = dt * (tau_r - sr * tcap[3])
    dwl = (m22 * bl - cc * br_) / det
    dwr = (m11 * br_ - cc * bl) / det
    wl1 = om[2] + dwl
    wr1 = om[3] + dwr
    stuck_l = sl == 0.0 or wl1 * sl < 0.0
    stuck_r = sr == 0.0 or wr1 * sr < 0.0
    if stuck_l and stuck_r:
        dwl = -om[2]
        dwr = -om[3]
    elif stuck_l:
        dwl = -om[2]
        dwr = (br_ - cc * dwl) / m22
        if (om[3] + dwr) * sr < 0.0:
            dwr = -om[3]
    elif stuck_r:
        dwr = -om[3]
        dwl = (bl - cc * dwr) / m11
        if (om[2] + dwl) * sl < 0.0:
            dwl = -om[2]
    om_new[2] = om[2] + dwl
    om_new[3] = om[3] + dwr
    # brake torque actually applied (opposing forward rotation positive), from each row
    tb_app[2] = tau_l - (m11 * dwl + cc * dwr) / dt
    tb_app[3] = tau_r - (cc * dwl + m22 * dwr) / dt

    # applied tyre forces (linearised in omega), slip and relaxation states
    fxa = [0.0] * 4
    lam_new = [0.0] * 4
    slip_kin = [0.0] * 4
    for i in range(4):
        dw = om_new[i] - om[i]
        fxa[i] = fxb[i] - dmp[i] * dw / r
        lr = lam_pred[i] - relax_a[i] * r * dw / dens[i]
        lam_new[i] = 1.0 if lr > 1.0 else (-1.0 if lr < -1.0 else lr)
        vl = vlong[i]
        wr = om_new[i] * r
        slip_kin[i] = (vl - wr) / max(abs(vl), abs(wr), veps)

    # --- body: tyre forces linearised in v_x (implicit: a braked bus comes to rest without
    # oscillating), resistances as Coulomb friction that cannot reverse the motion
    kc = 0.0
    sfx0 = 0.0
    for i in range(4):
        ci = cd_ if i < 2 else 1.0
        kc += kvx[i] * ci
        ft_w = -fyw[i]
        sfx0 += (-fxa[i] * cd_ - ft_w * sd_) if i < 2 else -fxa[i]
    drag = (
        0.5
        * p.vehicle_air_density_kg_m3
        * p.vehicle_drag_coefficient
        * p.vehicle_frontal_area_m2
        * vx
        * vx
    )
    roll = p.vehicle_rolling_resistance_coefficient * (fz[0] + fz[1] + fz[2] + fz[3])
    res = drag + roll
    m_eff = m + dt * kc
    vx_t = vx + dt * (sfx0 + m * vy * yr) / m_eff
    dres = dt * res / m_eff
    if vx_t > dres:
        vx1 = vx_t - dres
    elif vx_t < -dres:
        vx1 = vx_t + dres
    else:
        vx1 = 0.0
    dvx = vx1 - vx
    fxw = fxa  # what the wheels felt
    fxa = [fxa[i] + kvx[i] * dvx for i in range(4)]
    fbx = [0.0] * 4
    fby = [0.0] * 4
    for i in range(4):
        fl_w = -fxa[i]
        ft_w = -fyw[i]
        if i < 2:
            fbx[i] = fl_w * cd_ - ft_w * sd_
            fby[i] = fl_w * sd_ + ft_w * cd_
        else:
            fbx[i] = fl_w
            fby[i] = ft_w
    sfx = fbx[0] + fbx[1] + fbx[2] + fbx[3]
    sfy = fby[0] + fby[1] + fby[2] + fby[3]
    mz = 0.0
    for i in range(4):
        mz += wx[i] * fby[i] - wy[i] * fbx[i]
    res_app = sfx + m * vy * yr - m * dvx / dt  # resistance force actually applied (against +x)
    vy1 = vy + dt * (sfy / m - vx * yr)
    yr1 = yr + dt * mz / p.vehicle_yaw_inertia_kg_m2
    vxm = 0.5 * (vx + vx1)
    vym = 0.5 * (vy + vy1)
    yrm = 0.5 * (yr + yr1)
    yaw1 = psi_yaw + dt * yrm
    ym = 0.5 * (psi_yaw + yaw1)
    cm = cos(ym)
    sm = sin(ym)
    x1 = x0 + dt * (vxm * cm - vym * sm)
    y1 = y0 + dt * (vxm * sm + vym * cm)

    # --- energy accounting (mid-step velocities close the discrete balance)
    w_brake = 0.0
    w_slip = 0.0
    for i in range(4):
        wmid = 0.5 * (om[i] + om_new[i])
        w_brake += tb_app[i] * wmid
        pv = fbx[i] * (vxm - yrm * wy[i]) + fby[i] * (vym + yrm * wx[i])
        w_slip -= pv + r * fxw[i] * wmid
    w_m_mid = ratio * 0.25 * (om[2] + om_new[2] + om[3] + om_new[3])
    p_shaft = tm * w_m_mid
    if res > 0.0:
        drag_app = res_app * drag / res
        roll_app = res_app - drag_app
    else:
        drag_app = roll_app = 0.0

    # --- battery
    eta = p.motor_efficiency
    p_el = p_shaft / eta if p_shaft > 0.0 else p_shaft * eta
    p_chg, p_dis = battery_power_limits_w(p, soc)
    p_el = min(max(p_el, -p_chg), p_dis)
    ocv = ocv_v(p, soc)
    rin = p.battery_internal_resistance_ohm
    cur = 2.0 * p_el / (ocv + sqrt(max(ocv * ocv - 4.0 * rin * p_el, 0.0)))
    volt = ocv - rin * cur
    soc1 = soc - cur * dt / (3600.0 * p.battery_capacity_ah)
    soc1 = min(max(soc1, 0.0), 1.0)
    p_term = volt * cur

    return PlantState(
        t_s=s.t_s + dt,
        x_m=x1,
        y_m=y1,
        yaw_rad=yaw1,
        vx_mps=vx1,
        vy_mps=vy1,
        yaw_rate_rps=yr1,
        accel_x_mps2=(sfx - res_app) / m,
        accel_y_mps2=sfy / m,
        wheel_speed_rad_s=(om_new[0], om_new[1], om_new[2], om_new[3]),
        relaxed_slip=(lam_new[0], lam_new[1], lam_new[2], lam_new[3]),
        chamber_pressure_pa=(pres[0], pres[1], pres[2], pres[3]),
        line_pressure_pa=new_line,
        foot_valve_pressure_pa=p_fv,
        motor_torque_nm=tm,
        motor_angle_rad=s.motor_angle_rad + dt * w_m_mid,
        battery_soc=soc1,
        battery_voltage_v=volt,
        battery_current_a=cur,
        pedal=pedal,
        steer_rad=steer,
        slip=(slip_kin[0], slip_kin[1], slip_kin[2], slip_kin[3]),
        tyre_force_x_n=(fxa[0], fxa[1], fxa[2], fxa[3]),
        tyre_force_y_n=(fyw[0], fyw[1], fyw[2], fyw[3]),
        normal_load_n=fz,
        pneumatic_torque_nm=(tb_app[0], tb_app[1], tb_app[2], tb_app[3]),
        brake_work_j=s.brake_work_j + dt * w_brake,
        tyre_slip_work_j=s.tyre_slip_work_j + dt * w_slip,
        motor_shaft_work_j=s.motor_shaft_work_j + dt * p_shaft,
        drag_work_j=s.drag_work_j + dt * drag_app * vxm,
        rolling_work_j=s.rolling_work_j + dt * roll_app * vxm,
        battery_terminal_energy_j=s.battery_terminal_energy_j + dt * p_term,
        regen_energy_j=s.regen_energy_j + (dt * -p_term if p_term < 0.0 else 0.0),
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
        slip=s.slip,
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
