"""The electric city bus plant: pure, fixed-step, deterministic (no rclpy).

``step`` and ``advance`` run the plant's step, written once in ``cycle.py`` (``plant_step``,
interpreted here; the batch engine and the plant node run the same function compiled, through
``simulator.PlantSimulator``). It composes the subsystem models, each a module of named pure
formulas (docs/MODELS.md): ``pneumatics`` (foot valve, line dead time, modulator valves,
chambers, reservoir, compressor), ``motor``, ``battery``, ``tyre``, ``body`` and
``driveline``. Normal loads use the previous step's accelerations (quasi-static load transfer).
This module holds the rest: the initial state, the constants of a parameter set, what the
sensors and the ground-truth topics read from a state.

Delays live in the state: the line's past foot-valve pressures and the hose's past valve
commands (rebuilt if dt_s changes); the valve state acting on a chamber is its solenoids'
armature state, which follows the delayed command after the pull-in / drop-out delays. A
non-finite input or a valve state other than +1/0/-1 raises ValueError rather than poisoning the
state.

Energy (J, accumulated with mid-step velocities so that the discrete balance closes): kinetic
energy lost = brake_work + tyre_slip_work + drag_work + rolling_work + driveline_damping_work +
half-shaft spring energy gained - motor_shaft_work; battery_terminal_energy = motor_shaft_work +
motor_loss_work.

Sign conventions (docs/INTERFACES.md, Conventions): wheel brake torque positive = braking; motor
shaft torque positive = driving; tyre F_x positive = braking; battery terminal quantities
positive = discharge. Pressures gauge; wheel order fl, fr, rl, rr; valve commands +1 inflate,
0 hold, -1 exhaust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

from . import cycle, pneumatics
from .battery import BatteryConsts, battery_consts, open_circuit_voltage_v
from .battery import power_limits_w as _power_limits_w
from .body import BodyConsts, body_consts, contact_velocities_mps
from .driveline import DrivelineConsts, driveline_consts, shaft_energy_j
from .motor import MotorConsts, motor_consts, torque_limits_nm
from .params import PlantParams
from .pneumatics import PneumaticConsts, check_valve_cmd, delay_steps, pneumatic_consts
from .road import Road, Surface

# the records, defined in the leaf state.py, are imported from here too
from .state import PlantInputs as PlantInputs
from .state import PlantState as PlantState
from .state import Quad as Quad
from .tyre import TyreConsts, slip_ratio, tyre_consts

INFLATE, HOLD, EXHAUST = VALVE_INFLATE, VALVE_HOLD, VALVE_EXHAUST


@dataclass(frozen=True)
class Sensors:
    """What the physical I/O carries to the ECUs (and the BMS frame)."""

    wheel_speed_rad_s: Quad
    chamber_pressure_pa: Quad
    foot_valve_pressure_pa: float
    accel_x_mps2: float
    accel_y_mps2: float
    yaw_rate_rad_s: float
    motor_angle_rad: float
    motor_speed_rad_s: float
    motor_torque_nm: float
    pedal: float
    steer_rad: float
    soc_pct: float
    pack_voltage_v: float
    pack_discharge_current_a: float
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
    yaw_rate_rad_s: float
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
    battery_discharge_current_a: float
    battery_discharge_power_w: float  # V * I at the terminals, positive = discharge
    battery_charged_energy_j: float  # gross charge energy (>= 0)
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
    battery_net_discharge_energy_j: float  # integral of V * I dt, positive = net discharge
    halfshaft_twist_rad: tuple[float, float] = (0.0, 0.0)
    halfshaft_torque_nm: float = 0.0
    halfshaft_energy_j: float = 0.0
    driveline_damping_work_j: float = 0.0
    motor_loss_work_j: float = 0.0
    chamber_temperature_k: Quad = (0.0, 0.0, 0.0, 0.0)
    valve_state: tuple[int, int, int, int] = (INFLATE, INFLATE, INFLATE, INFLATE)
    reservoir_pressure_pa: float = 0.0  # service reservoir, gauge
    air_used_nl: float = 0.0  # drawn by the chambers, normal litres (DIN 1343: 1.01325 bar, 0 C)
    # Slip of peak friction of the surface under each wheel (`Surface.lambda_peak`).
    slip_opt: Quad = (0.0, 0.0, 0.0, 0.0)
    slip_opt_fl: float = 0.0
    slip_opt_fr: float = 0.0
    slip_opt_rl: float = 0.0
    slip_opt_rr: float = 0.0
    # Brake torque APPLIED to each wheel, braking positive: the pneumatic brake's capacity
    # K_b max(P - P_thr, 0) (what the chamber presses, whether the wheel turns or not; the
    # transmitted pneumatic_torque_nm is at most this) plus the motor's own torque at the wheel,
    # -i T_m / 2 on each rear wheel (the open differential splits it equally; the half-shaft
    # torque in brake_torque_nm differs from it by the rotor's inertia and the shafts' twist).
    applied_brake_torque_nm: Quad = (0.0, 0.0, 0.0, 0.0)
    applied_brake_torque_fl_nm: float = 0.0
    applied_brake_torque_fr_nm: float = 0.0
    applied_brake_torque_rl_nm: float = 0.0
    applied_brake_torque_rr_nm: float = 0.0
    # Free air stored in the service reservoir: what it gives until it is at atmospheric
    # pressure, m = P_gauge V_res / (R T_s), in normal litres (DIN 1343).
    reservoir_free_air_nl: float = 0.0


class PlantConsts(NamedTuple):
    """Per-parameter-set constants of every subsystem (a tuple: the step unpacks it)."""

    params: PlantParams  # the set they were built from (the cache's identity check)
    body: BodyConsts
    tyre: TyreConsts
    pneumatic: PneumaticConsts
    motor: MotorConsts
    battery: BatteryConsts
    driveline: DrivelineConsts


# id(params) -> PlantConsts. Keyed by identity, not by value: hashing a ~90-field frozen
# dataclass every step would cost more than the step's arithmetic. The entry holds the params
# object, so its id cannot be reused while cached; the cache is cleared when it grows large.
_CONSTS_CACHE: dict[int, PlantConsts] = {}
_CONSTS_CACHE_SIZE = 64


def plant_consts(p: PlantParams) -> PlantConsts:
    """The constants of ``p``, built once per parameter set."""
    c = _CONSTS_CACHE.get(id(p))
    if c is not None and c.params is p:
        return c
    c = PlantConsts(
        p,
        body_consts(p),
        tyre_consts(p),
        pneumatic_consts(p),
        motor_consts(p),
        battery_consts(p),
        driveline_consts(p),
    )
    if len(_CONSTS_CACHE) >= _CONSTS_CACHE_SIZE:
        _CONSTS_CACHE.clear()
    _CONSTS_CACHE[id(p)] = c
    return c


def orifice_mass_flow_kg_s(
    p: PlantParams, area_m2: float, p_up_abs_pa: float, p_down_abs_pa: float
) -> float:
    """Compressible orifice mass flow (kg/s) from p_up to p_down (>= 0; 0 if p_down >= p_up).

    ``area_m2`` is the geometric area; C_d is applied here. Formula: ebus_plant.pneumatics.
    """
    return pneumatics.orifice_mass_flow_kg_s(
        p.brake_valve_discharge_coefficient * area_m2,
        p_up_abs_pa,
        p_down_abs_pa,
        plant_consts(p).pneumatic,
    )


def ocv_v(p: PlantParams, soc: float) -> float:
    """Open-circuit voltage, linear in the table between SOC points 0, 0.1, ..., 1."""
    return open_circuit_voltage_v(soc, p.battery_ocv_table_v)


def battery_power_limits_w(p: PlantParams, soc: float) -> tuple[float, float]:
    """(max charge, max discharge) terminal power (both >= 0) from power and current limits."""
    return _power_limits_w(ocv_v(p, soc), soc, plant_consts(p).battery)


def motor_torque_limits_nm(
    p: PlantParams, motor_speed_rad_s: float, soc: float
) -> tuple[float, float]:
    """(max regen magnitude, max drive magnitude) shaft torque at this speed and SOC.

    Envelope T_max below base speed, P_max / |omega| above; regen scaled by the low-speed fade;
    both further limited so the terminal power stays within the battery's limits.
    """
    p_chg, p_dis = battery_power_limits_w(p, soc)
    return torque_limits_nm(motor_speed_rad_s, p_chg, p_dis, plant_consts(p).motor)


def wheel_surfaces(
    road: Road, x_m: float, y_m: float, yaw_rad: float, k: BodyConsts
) -> tuple[Surface, Surface, Surface, Surface]:
    """The surface under each wheel's contact patch (fl, fr, rl, rr) at this pose."""
    if road.kind == "uniform":
        a = road.a
        return (a, a, a, a)
    cpsi = math.cos(yaw_rad)
    spsi = math.sin(yaw_rad)
    wx = k.wheel_x_m
    wy = k.wheel_y_m
    at = road.surface_at
    return (
        at(x_m + wx[0] * cpsi - wy[0] * spsi, y_m + wx[0] * spsi + wy[0] * cpsi),
        at(x_m + wx[1] * cpsi - wy[1] * spsi, y_m + wx[1] * spsi + wy[1] * cpsi),
        at(x_m + wx[2] * cpsi - wy[2] * spsi, y_m + wx[2] * spsi + wy[2] * cpsi),
        at(x_m + wx[3] * cpsi - wy[3] * spsi, y_m + wx[3] * spsi + wy[3] * cpsi),
    )


def initial_state(p: PlantParams, initial_speed_mps: float, soc: float) -> PlantState:
    """The bus rolling straight at ``initial_speed_mps`` (>= 0), brakes released."""
    if not (math.isfinite(initial_speed_mps) and initial_speed_mps >= 0.0):
        raise ValueError(f"initial_speed_mps must be finite and >= 0, got {initial_speed_mps!r}")
    if not (math.isfinite(soc) and 0.0 <= soc <= 1.0):
        raise ValueError(f"soc must be within 0..1, got {soc!r}")
    w = initial_speed_mps / p.wheel_radius_m
    zero: Quad = (0.0, 0.0, 0.0, 0.0)
    pk = plant_consts(p).pneumatic
    return PlantState(
        t_s=0.0,
        x_m=0.0,
        y_m=0.0,
        yaw_rad=0.0,
        vx_mps=float(initial_speed_mps),
        vy_mps=0.0,
        yaw_rate_rad_s=0.0,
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
        battery_discharge_current_a=0.0,
        pedal=0.0,
        steer_rad=0.0,
        tyre_force_x_n=zero,
        tyre_force_y_n=zero,
        normal_load_n=plant_consts(p).body.static_load_n,
        pneumatic_torque_nm=zero,
        brake_work_j=0.0,
        tyre_slip_work_j=0.0,
        motor_shaft_work_j=0.0,
        drag_work_j=0.0,
        rolling_work_j=0.0,
        battery_net_discharge_energy_j=0.0,
        battery_charged_energy_j=0.0,
        motor_speed_rad_s=w * p.driveline_ratio,
        halfshaft_twist_rad=(0.0, 0.0),
        halfshaft_torque_nm=0.0,
        driveline_damping_work_j=0.0,
        motor_loss_work_j=0.0,
        chamber_temperature_k=(pk.supply_temperature_k,) * 4,
        valve_state=(INFLATE, INFLATE, INFLATE, INFLATE),  # solenoids de-energised
        solenoid_pending_s=(0.0,) * 8,
        valve_cmd_line=(),
        reservoir_pressure_pa=pk.reservoir_initial_pressure_pa,
        compressor_on=pk.reservoir_initial_pressure_pa < pk.compressor_cut_in_pressure_pa,
        air_used_kg=0.0,
    )


def _checked(u: PlantInputs, dt_s: float) -> None:
    """Raise ValueError for inputs the step may not take: non-finite, or a bad valve state."""
    code = cycle.input_error((1, 1, 1, 1), u.motor_torque_cmd_nm, u.pedal, u.steer_rad, dt_s)
    if code == cycle.NON_FINITE:
        raise ValueError(f"non-finite plant input or step: {u!r}, dt_s={dt_s!r}")
    check_valve_cmd(u.valve_cmd)


def advance(
    s: PlantState, u: PlantInputs, p: PlantParams, road: Road, duration_s: float, dt_s: float
) -> PlantState:
    """``round(duration_s / dt_s)`` steps of ``dt_s`` (1 ms nominal) with the same inputs: the
    cycle's ``plant_step`` (``cycle.py``), interpreted. Pure and deterministic; a non-finite
    input or a valve state other than +1/0/-1 raises ValueError."""
    _checked(u, dt_s)
    c = _CONSTS_CACHE.get(id(p))
    if c is None or c.params is not p:
        c = plant_consts(p)
    pk = c.pneumatic
    n_line = delay_steps(pk.line_dead_time_s, dt_s)
    n_hose = delay_steps(pk.modulator_line_delay_s, dt_s)
    y = cycle.flatten(s, n_line, n_hose)
    consts, rt, valves = c[1:], cycle.road_tuple(road), tuple(u.valve_cmd)
    torque, pedal, steer = u.motor_torque_cmd_nm, u.pedal, u.steer_rad
    for _ in range(round(duration_s / dt_s)):
        cycle.plant_step(y, valves, torque, pedal, steer, dt_s, n_line, n_hose, consts, rt)
    return cycle.unflatten(y, n_line)


def step(s: PlantState, u: PlantInputs, p: PlantParams, road: Road, dt_s: float) -> PlantState:
    """Advance the plant by one fixed step ``dt_s`` (1 ms nominal): ``advance`` by one step."""
    return advance(s, u, p, road, dt_s, dt_s) if dt_s > 0.0 else _checked(u, dt_s)


def sense(s: PlantState, p: PlantParams, road: Road) -> Sensors:
    """Sensor values of the physical I/O (ideal sensors; quantisation is the wire's job)."""
    w_m = s.motor_speed_rad_s
    p_chg, p_dis = battery_power_limits_w(p, s.battery_soc)
    return Sensors(
        wheel_speed_rad_s=s.wheel_speed_rad_s,
        chamber_pressure_pa=s.chamber_pressure_pa,
        foot_valve_pressure_pa=s.foot_valve_pressure_pa,
        accel_x_mps2=s.accel_x_mps2,
        accel_y_mps2=s.accel_y_mps2,
        yaw_rate_rad_s=s.yaw_rate_rad_s,
        motor_angle_rad=s.motor_angle_rad,
        motor_speed_rad_s=w_m,
        motor_torque_nm=s.motor_torque_nm,
        pedal=s.pedal,
        steer_rad=s.steer_rad,
        soc_pct=100.0 * s.battery_soc,
        pack_voltage_v=s.battery_voltage_v,
        pack_discharge_current_a=s.battery_discharge_current_a,
        max_charge_power_w=p_chg,
        max_discharge_power_w=p_dis,
    )


def kinetic_energy_j(s: PlantState, p: PlantParams) -> float:
    """Translational + yaw + wheel spin + motor rotor kinetic energy."""
    om = s.wheel_speed_rad_s
    w_m = s.motor_speed_rad_s
    return 0.5 * (
        p.vehicle_mass_kg * (s.vx_mps**2 + s.vy_mps**2)
        + p.vehicle_yaw_inertia_kg_m2 * s.yaw_rate_rad_s**2
        + p.wheel_front_inertia_kg_m2 * (om[0] ** 2 + om[1] ** 2)
        + p.wheel_rear_inertia_kg_m2 * (om[2] ** 2 + om[3] ** 2)
        + p.motor_inertia_kg_m2 * w_m**2
    )


def kinematic_slip(s: PlantState, p: PlantParams) -> Quad:
    """Longitudinal slip of each wheel from the state's body and wheel speeds (braking positive)."""
    c = plant_consts(p)
    vl, _ = contact_velocities_mps(
        s.vx_mps, s.vy_mps, s.yaw_rate_rad_s, math.cos(s.steer_rad), math.sin(s.steer_rad), c.body
    )
    r = c.tyre.radius_m
    veps = c.tyre.min_slip_speed_mps
    om = s.wheel_speed_rad_s
    return (
        slip_ratio(vl[0], om[0] * r, veps)[0],
        slip_ratio(vl[1], om[1] * r, veps)[0],
        slip_ratio(vl[2], om[2] * r, veps)[0],
        slip_ratio(vl[3], om[3] * r, veps)[0],
    )


def truth(s: PlantState, p: PlantParams, road: Road) -> Truth:
    """Ground truth for /plant/odom, /plant/wheels, /plant/tyres, /plant/brakes, /plant/powertrain."""
    dk = plant_consts(p).driveline
    om = s.wheel_speed_rad_s
    w_m = s.motor_speed_rad_s
    surfaces = wheel_surfaces(road, s.x_m, s.y_m, s.yaw_rad, plant_consts(p).body)
    mu = tuple(sf.mu_peak for sf in surfaces)
    tm_wheel = -s.halfshaft_torque_nm  # braking positive
    motor_brake = (0.0, 0.0, tm_wheel, tm_wheel)
    pn = s.pneumatic_torque_nm
    lam = tuple(sf.lambda_peak for sf in surfaces)
    pk = plant_consts(p).pneumatic
    cap = tuple(
        pneumatics.brake_torque_nm(kb, pc, pk)
        for kb, pc in zip(pk.brake_gain_nm_per_pa, s.chamber_pressure_pa, strict=True)
    )
    motor_applied = -0.5 * dk.ratio * s.motor_torque_nm  # per rear wheel, braking positive
    applied = (cap[0], cap[1], cap[2] + motor_applied, cap[3] + motor_applied)
    return Truth(
        t_s=s.t_s,
        x_m=s.x_m,
        y_m=s.y_m,
        yaw_rad=s.yaw_rad,
        vx_mps=s.vx_mps,
        vy_mps=s.vy_mps,
        yaw_rate_rad_s=s.yaw_rate_rad_s,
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
        battery_discharge_current_a=s.battery_discharge_current_a,
        battery_discharge_power_w=s.battery_voltage_v * s.battery_discharge_current_a,
        battery_charged_energy_j=s.battery_charged_energy_j,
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
        battery_net_discharge_energy_j=s.battery_net_discharge_energy_j,
        halfshaft_twist_rad=s.halfshaft_twist_rad,
        halfshaft_torque_nm=s.halfshaft_torque_nm,
        halfshaft_energy_j=shaft_energy_j(s.halfshaft_twist_rad, dk),
        driveline_damping_work_j=s.driveline_damping_work_j,
        motor_loss_work_j=s.motor_loss_work_j,
        chamber_temperature_k=s.chamber_temperature_k,
        valve_state=s.valve_state,
        reservoir_pressure_pa=s.reservoir_pressure_pa,
        air_used_nl=s.air_used_kg * pk.normal_litres_per_kg,
        slip_opt=lam,
        slip_opt_fl=lam[0],
        slip_opt_fr=lam[1],
        slip_opt_rl=lam[2],
        slip_opt_rr=lam[3],
        applied_brake_torque_nm=applied,
        applied_brake_torque_fl_nm=applied[0],
        applied_brake_torque_fr_nm=applied[1],
        applied_brake_torque_rl_nm=applied[2],
        applied_brake_torque_rr_nm=applied[3],
        reservoir_free_air_nl=s.reservoir_pressure_pa
        / pk.reservoir_pa_per_kg
        * pk.normal_litres_per_kg,
    )
