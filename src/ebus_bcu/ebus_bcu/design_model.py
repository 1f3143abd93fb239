"""The BCU team's own design models (not the plant): for tuning and for the control-law tests.

Two models, both pure and deterministic:

- the quarter-vehicle (`quarter_derivatives`; docs/CONTROL.md, "The phase-plane law"), on which
  the phase-plane law is derived, with a Burckhardt road;
- `BusModel`, a small longitudinal 4-wheel bus: body with quasi-static load transfer, four wheel
  spins, Burckhardt tyres with a relaxation length, rear wheels driven by the motor through an
  open differential with the motor's inertia, three-state chamber valves with orifice-shaped filling
  towards the foot-valve pressure and choked exhaust, and a switching delay, a first-order motor with
  a torque/power envelope and low-speed regen fade. Deliberately a little different from the
  BCU's calibration (time constants, inertias), so tests see model error. `simulate_stop` closes
  the loop with the pure BCU step, emulating the MCU (envelope clip + first-order lag, status one
  cycle late) and the VCU (linear pedal-to-decel map, full regen allowance).

Units SI; wheel brake torque positive = braking; motor shaft torque positive = driving.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ebus_bcu.bcu import initial_state, step
from ebus_bcu.params import BcuParams
from ebus_bcu.records import BcuInputs, BcuOutputs, BcuState

#: Burckhardt coefficients (c1, c2, c3) of mu(s) = c1 (1 - exp(-c2 s)) - c3 s (Burckhardt 1993, as
#: tabulated by Kiencke and Nielsen, Automotive Control Systems).
BURCKHARDT = {
    "dry_asphalt": (1.2801, 23.99, 0.52),
    "wet_asphalt": (0.857, 33.822, 0.347),
    "dry_concrete": (1.1973, 25.168, 0.5373),
    "dry_cobblestone": (1.3713, 6.4565, 0.6691),
    "wet_cobblestone": (0.4004, 33.7080, 0.1204),
    "snow": (0.1946, 94.129, 0.0646),
    "ice": (0.05, 306.39, 0.0),
}


def mu_burckhardt(slip: float, surface: str) -> float:
    """Longitudinal friction coefficient at slip (braking positive; odd in slip)."""
    c1, c2, c3 = BURCKHARDT[surface]
    s = abs(slip)
    return math.copysign(c1 * (1.0 - math.exp(-c2 * s)) - c3 * s, slip)


def peak_slip(surface: str) -> float:
    """Slip of the friction peak (1 where the curve has none, e.g. ice with c3 = 0)."""
    c1, c2, c3 = BURCKHARDT[surface]
    if c3 <= 0.0:
        return 1.0
    return min(1.0, math.log(c1 * c2 / c3) / c2)


def quarter_derivatives(
    v_mps: float,
    omega_rad_s: float,
    brake_torque_nm: float,
    surface: str,
    mass_kg: float,
    inertia_kg_m2: float,
    radius_m: float,
    gravity_mps2: float,
) -> tuple[float, float, float]:
    """Quarter vehicle: (dv/dt, domega/dt, F_x) with F_x = mu(lambda) m g; the wheel never
    turns backwards (a brake holds a stopped wheel)."""
    s = (v_mps - omega_rad_s * radius_m) / max(v_mps, 1e-3)
    fx = mu_burckhardt(s, surface) * mass_kg * gravity_mps2
    dv = -fx / mass_kg
    domega = (fx * radius_m - brake_torque_nm) / inertia_kg_m2
    if omega_rad_s <= 0.0 and domega < 0.0:
        domega = 0.0
    return dv, domega, fx


# --- 4-wheel longitudinal bus ------------------------------------------------------------------
@dataclass(frozen=True)
class BusConfig:
    """Design-model bus. Defaults: a 12 m e-bus, laden (all values assumed)."""

    mass_kg: float = 18000.0
    front_share: float = 0.36
    cg_height_m: float = 1.05
    wheelbase_m: float = 5.9
    wheel_radius_m: float = 0.48
    wheel_inertia_front_kg_m2: float = 11.0
    wheel_inertia_rear_kg_m2: float = 24.0
    motor_inertia_kg_m2: float = 0.45
    driveline_ratio: float = 6.2
    brake_gain_front_nm_per_pa: float = 0.042
    brake_gain_rear_nm_per_pa: float = 0.036
    brake_threshold_pa: float = 30000.0
    supply_max_pa: float = 800000.0
    foot_valve_tau_s: float = 0.08
    inflate_rate_1_s: float = 2.5  # choked fill: dP/dt = rate * P_supply_abs
    # choked exhaust of the absolute pressure: the plant's 8 mm quick-release exhaust. These two
    # were set ~12 % slower than the BCU's calibration of the former 1 L chamber (2.8 1/s,
    # 0.089 s); the law's gains were designed on them and were not re-designed for the 0.76 L
    # chamber (bcu.yaml: 3.7 1/s, 0.068 s), so the design model is now ~30 % slower than it
    exhaust_tau_s: float = 0.10
    atmospheric_pa: float = 101325.0
    # dead time of a valve switch: the plant's nominal 4 ms solenoid + 3 ms hose (plant_laden.yaml
    # brake.solenoid_*_s, modulator_line_delay_s), what the BCU believes (valve_latency_s)
    valve_delay_s: float = 0.007
    relaxation_length_m: float = 0.25
    relaxation_min_speed_mps: float = 5.0
    motor_tau_s: float = 0.015
    motor_max_torque_nm: float = 2500.0
    motor_max_power_w: float = 250000.0
    regen_fade_full_rad_s: float = 60.0
    regen_fade_zero_rad_s: float = 15.0
    max_decel_demand_mps2: float = 8.0
    resistance_force_n: float = 1500.0
    gravity_mps2: float = 9.81
    surface: str = "dry_asphalt"

    @staticmethod
    def unladen(**kw) -> BusConfig:
        return BusConfig(mass_kg=12500.0, front_share=0.35, cg_height_m=1.0, **kw)


@dataclass(frozen=True)
class BusState:
    t_s: float
    v_mps: float
    x_m: float
    omega_rad_s: tuple[float, ...]
    fx_n: tuple[float, ...]
    pressure_pa: tuple[float, ...]
    foot_valve_pa: float
    valve_eff: tuple[int, ...]
    valve_cmd: tuple[int, ...]
    valve_since_s: tuple[float, ...]
    motor_torque_nm: float
    accel_mps2: float = 0.0
    regen_shaft_energy_j: float = 0.0  # net energy in at the motor shaft (+ = recovered)


def bus_initial(cfg: BusConfig, v0_mps: float) -> BusState:
    w = v0_mps / cfg.wheel_radius_m
    return BusState(
        0.0, v0_mps, 0.0, (w,) * 4, (0.0,) * 4, (0.0,) * 4, 0.0, (1,) * 4, (1,) * 4, (0.0,) * 4, 0.0
    )


def motor_envelope(cfg: BusConfig, motor_speed_rad_s: float) -> tuple[float, float]:
    """(available regen magnitude, available drive magnitude) at a motor speed, N m."""
    w = abs(motor_speed_rad_s)
    t = min(cfg.motor_max_torque_nm, cfg.motor_max_power_w / max(w, 1e-6))
    fade = (w - cfg.regen_fade_zero_rad_s) / (cfg.regen_fade_full_rad_s - cfg.regen_fade_zero_rad_s)
    return t * min(1.0, max(0.0, fade)), t


def bus_step(
    cfg: BusConfig,
    s: BusState,
    valve_cmd: tuple[int, ...],
    motor_cmd_nm: float,
    pedal: float,
    dt: float,
) -> BusState:
    """One explicit step (semi-implicit for the wheels) of the design bus."""
    r, g = cfg.wheel_radius_m, cfg.gravity_mps2
    t = s.t_s + dt
    since = list(s.valve_since_s)
    eff = list(s.valve_eff)
    for i in range(4):
        if valve_cmd[i] != s.valve_cmd[i]:
            since[i] = 0.0
        else:
            since[i] += dt
        if since[i] >= cfg.valve_delay_s:
            eff[i] = valve_cmd[i]
    foot = s.foot_valve_pa + dt / cfg.foot_valve_tau_s * (
        pedal * cfg.supply_max_pa - s.foot_valve_pa
    )
    pres = []
    atm = cfg.atmospheric_pa
    for i in range(4):
        pi = s.pressure_pa[i]
        if eff[i] == 1 and foot > pi:
            ratio = (pi + atm) / (foot + atm)
            flow = (
                1.0 if ratio <= 0.528 else math.sqrt(max(0.0, 1 - ((ratio - 0.528) / 0.472) ** 2))
            )
            pi = min(foot, pi + dt * cfg.inflate_rate_1_s * (foot + atm) * flow)
        elif eff[i] == -1 or (eff[i] == 1 and foot < pi):
            floor = 0.0 if eff[i] == -1 else foot  # inflate with a lower line: vents to the line
            pi = max(floor, pi - dt * (pi + atm) / cfg.exhaust_tau_s)
        pres.append(max(pi, 0.0))
    motor = s.motor_torque_nm + dt / cfg.motor_tau_s * (motor_cmd_nm - s.motor_torque_nm)
    # loads with quasi-static transfer from the last deceleration
    decel = -s.accel_mps2
    transfer = cfg.mass_kg * decel * cfg.cg_height_m / cfg.wheelbase_m
    fz_front = (cfg.mass_kg * g * cfg.front_share + transfer) / 2
    fz_rear = (cfg.mass_kg * g * (1 - cfg.front_share) - transfer) / 2
    fz = (fz_front, fz_front, max(fz_rear, 0.0), max(fz_rear, 0.0))
    fx = []
    for i in range(4):
        slip = (s.v_mps - s.omega_rad_s[i] * r) / max(s.v_mps, 0.5)
        f_ss = mu_burckhardt(slip, cfg.surface) * fz[i]
        # low-speed damping: the lag's rate v / sigma is floored (a pure v / sigma leaves the
        # wheel-tyre mode almost undamped below ~5 m/s; real carcasses damp it)
        rate = max(s.v_mps, cfg.relaxation_min_speed_mps) / cfg.relaxation_length_m
        a = min(1.0, rate * dt)
        fx.append(s.fx_n[i] + a * (f_ss - s.fx_n[i]))
    gain = (cfg.brake_gain_front_nm_per_pa,) * 2 + (cfg.brake_gain_rear_nm_per_pa,) * 2
    tb = [gain[i] * max(pres[i] - cfg.brake_threshold_pa, 0.0) for i in range(4)]
    omega = list(s.omega_rad_s)
    # front wheels
    for i in (0, 1):
        w = omega[i] + dt * (fx[i] * r - tb[i]) / cfg.wheel_inertia_front_kg_m2
        omega[i] = max(w, 0.0)
    # rear wheels via an open differential with the motor's inertia (half-shaft torque th)
    jw, jm, ig = cfg.wheel_inertia_rear_kg_m2, cfg.motor_inertia_kg_m2, cfg.driveline_ratio
    sum_load = tb[2] - fx[2] * r + tb[3] - fx[3] * r  # braking loads on the diff
    th = (motor + jm * ig * sum_load / (2 * jw)) / (jm * ig / jw + 2 / ig)
    for i in (2, 3):
        w = omega[i] + dt * (th - tb[i] + fx[i] * r) / jw
        omega[i] = max(w, 0.0)
    force = sum(fx) + (cfg.resistance_force_n if s.v_mps > 0 else 0.0)
    accel = -force / cfg.mass_kg
    v = max(s.v_mps + dt * accel, 0.0)
    if v == 0.0:
        accel = 0.0
    motor_speed = ig * (omega[2] + omega[3]) / 2
    regen = s.regen_shaft_energy_j - motor * motor_speed * dt
    return BusState(
        t,
        v,
        s.x_m + v * dt,
        tuple(omega),
        tuple(fx),
        tuple(pres),
        foot,
        tuple(eff),
        tuple(valve_cmd),
        tuple(since),
        motor,
        accel,
        regen,
    )


@dataclass
class StopTrace:
    """Per-cycle record of a closed-loop stop (lists, one entry per BCU cycle)."""

    t_s: list[float] = field(default_factory=list)
    v_mps: list[float] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    true_slip: list[tuple[float, ...]] = field(default_factory=list)
    outputs: list[BcuOutputs] = field(default_factory=list)
    inputs: list[BcuInputs] = field(default_factory=list)
    motor_torque_nm: list[float] = field(default_factory=list)
    regen_shaft_energy_j: list[float] = field(default_factory=list)


def simulate_stop(
    params: BcuParams,
    cfg: BusConfig,
    v0_mps: float,
    pedal: float = 1.0,
    brake_at_s: float = 0.2,
    pedal_rise_s: float = 0.15,
    t_end_s: float = 15.0,
    v_stop_mps: float = 0.5,
    dt_s: float = 0.0005,
    mcu_valid_until_s: float = math.inf,
    sensor_fault: tuple[int, str, float] | None = None,
) -> StopTrace:
    """Closed loop design bus + pure BCU step at ``params.cycle_s``; see the module docstring.

    ``sensor_fault`` = (wheel index, "stuck" | "zero", from t_s) corrupts one wheel-speed reading.
    """
    s = bus_initial(cfg, v0_mps)
    bcu: BcuState = initial_state(params)
    n_sub = round(params.cycle_s / dt_s)
    ig = cfg.driveline_ratio
    out = StopTrace()
    motor_cmd = 0.0
    valves = (1, 1, 1, 1)
    stuck_value: float | None = None
    status = (0.0, 0.0, *motor_envelope(cfg, v0_mps / cfg.wheel_radius_m * ig))
    while s.t_s < t_end_s and s.v_mps > v_stop_mps:
        t = s.t_s
        ped = 0.0 if t < brake_at_s else min(1.0, (t - brake_at_s) / pedal_rise_s) * pedal
        wheel = list(s.omega_rad_s)
        if sensor_fault is not None and t >= sensor_fault[2]:
            k, kind, _ = sensor_fault
            if kind == "stuck":
                stuck_value = wheel[k] if stuck_value is None else stuck_value
                wheel[k] = stuck_value
            else:
                wheel[k] = 0.0
        mcu_ok = t < mcu_valid_until_s
        inp = BcuInputs(
            t_s=t,
            wheel_speed_rad_s=tuple(wheel),
            chamber_pressure_pa=s.pressure_pa,
            foot_valve_pressure_pa=s.foot_valve_pa,
            accel_x_mps2=s.accel_mps2,
            yaw_rate_rad_s=0.0,
            pedal_travel=ped,
            demand_decel_mps2=ped * cfg.max_decel_demand_mps2,
            vehicle_mode=1 if ped > 0 else 0,
            vcu_demand_valid=True,
            regen_allowance_nm=cfg.motor_max_torque_nm,
            regen_enable=True,
            regen_allowance_valid=True,
            mcu_actual_torque_nm=status[0],
            mcu_motor_speed_rad_s=status[1],
            mcu_avail_regen_nm=status[2],
            mcu_avail_drive_nm=status[3],
            mcu_fault_flags=0,
            mcu_valid=mcu_ok,
        )
        bcu, o = step(bcu, inp, params)
        valves = o.valve_cmd
        # MCU emulation: clip the request to its own envelope; zero without a valid link
        w_m = ig * (s.omega_rad_s[2] + s.omega_rad_s[3]) / 2
        regen_av, drive_av = motor_envelope(cfg, w_m)
        motor_cmd = min(drive_av, max(-regen_av, o.motor_torque_request_nm)) if mcu_ok else 0.0
        for _ in range(n_sub):
            s = bus_step(cfg, s, valves, motor_cmd, ped, dt_s)
        w_m = ig * (s.omega_rad_s[2] + s.omega_rad_s[3]) / 2
        status = (s.motor_torque_nm, w_m, *motor_envelope(cfg, w_m))
        out.t_s.append(s.t_s)
        out.v_mps.append(s.v_mps)
        out.x_m.append(s.x_m)
        out.true_slip.append(
            tuple((s.v_mps - w * cfg.wheel_radius_m) / max(s.v_mps, 0.5) for w in s.omega_rad_s)
        )
        out.outputs.append(o)
        out.inputs.append(inp)
        out.motor_torque_nm.append(s.motor_torque_nm)
        out.regen_shaft_energy_j.append(s.regen_shaft_energy_j)
    return out
