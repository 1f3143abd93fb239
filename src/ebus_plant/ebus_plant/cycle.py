"""The plant's cycle, written once: the 1 kHz step, the driver and the modulator faults.

Every function here is in the subset of Python that numba compiles, and runs as it is too:
``compiled.py`` compiles these very functions (their own code, re-bound to compiled copies of
the formulas they call); without numba, or with ``EBUS_COMPILED=0``, they run interpreted, with
the same results bit for bit. ``plant.step`` is ``plant_step`` on one flattened state.

The state is a flat array (a list when interpreted): ``PlantState``'s fields in their order,
the tuples spread out, then the two delay lines of run-dependent length (the foot-valve line's
pressures, the hose's valve commands, oldest first, as shift registers). The offsets are
generated from ``PlantState``'s field list (``OFFSETS``) and read through named constants: no
literal index. Integers and booleans are held as floats; ``unflatten`` gives them their types.

Each step, in order: driver (pedal ramp; the lane-keeping driver's sights as a ring buffer of
``reaction_s``), the modulator faults on the commanded valves, then the plant: steering and foot
valve, the line's dead time, the hose's delay and the solenoids, the chambers and reservoir,
battery limits and motor torque, tyre forces at the old state, implicit wheel spin, applied tyre
forces, implicit v_x, body motion, energy integrals and battery (docs/MODELS.md).
"""

from __future__ import annotations

import math
from typing import Any

from .battery import battery_step, open_circuit_voltage_v, power_limits_w
from .body import (
    air_drag_n,
    body_frame_forces,
    contact_velocities_mps,
    free_wheel_spin,
    friction_powers_w,
    longitudinal_speed_mps,
    normal_loads_n,
    planar_motion,
    steering_angle_rad,
)
from .driveline import driven_axle_spin, shaft_energy_j
from .motor import electrical_power_w, shaft_torque_nm, torque_limits_nm
from .pneumatics import brake_circuit, foot_valve_pressure_pa, modulator_valves, reservoir
from .state import PlantState
from .tyre import (
    applied_tyre_force,
    rolling_power_w,
    rolling_resistance_moments_nm,
    tyre_forces,
    wheel_friction_split_nm,
)

# --- the state's layout, from PlantState's field list ----------------------------------------

_LENGTHS = {
    "wheel_speed_rad_s": 4,
    "relaxed_slip": 4,
    "chamber_pressure_pa": 4,
    "tyre_force_x_n": 4,
    "tyre_force_y_n": 4,
    "normal_load_n": 4,
    "pneumatic_torque_nm": 4,
    "chamber_temperature_k": 4,
    "valve_state": 4,
    "halfshaft_twist_rad": 2,
    "solenoid_pending_s": 8,
}
INT_FIELDS = frozenset({"valve_state", "valve_cmd_line"})
BOOL_FIELDS = frozenset({"compressor_on"})
BUFFERS = ("line_pressure_pa", "valve_cmd_line")  # of run-dependent length: at the end


def _layout() -> tuple[dict[str, tuple[int, int]], int]:
    """field -> (offset, length; 0 for a scalar), and the size of the fixed part."""
    offsets: dict[str, tuple[int, int]] = {}
    i = 0
    for name in PlantState._fields:
        if name in BUFFERS:
            continue
        n = _LENGTHS.get(name, 0)
        offsets[name] = (i, n)
        i += n or 1
    return offsets, i


OFFSETS, FIXED_SIZE = _layout()


def _at(name: str) -> int:
    return OFFSETS[name][0]


T_S = _at("t_s")
X_M = _at("x_m")
Y_M = _at("y_m")
YAW = _at("yaw_rad")
VX = _at("vx_mps")
VY = _at("vy_mps")
YAW_RATE = _at("yaw_rate_rad_s")
AX = _at("accel_x_mps2")
AY = _at("accel_y_mps2")
OMEGA = _at("wheel_speed_rad_s")
RELAXED_SLIP = _at("relaxed_slip")
CHAMBER = _at("chamber_pressure_pa")
FOOT_VALVE = _at("foot_valve_pressure_pa")
MOTOR_TORQUE = _at("motor_torque_nm")
MOTOR_ANGLE = _at("motor_angle_rad")
SOC = _at("battery_soc")
VOLTAGE = _at("battery_voltage_v")
CURRENT = _at("battery_discharge_current_a")
PEDAL = _at("pedal")
STEER = _at("steer_rad")
FX = _at("tyre_force_x_n")
FY = _at("tyre_force_y_n")
FZ = _at("normal_load_n")
PNEUMATIC_TORQUE = _at("pneumatic_torque_nm")
BRAKE_WORK = _at("brake_work_j")
SLIP_WORK = _at("tyre_slip_work_j")
SHAFT_WORK = _at("motor_shaft_work_j")
DRAG_WORK = _at("drag_work_j")
ROLLING_WORK = _at("rolling_work_j")
NET_DISCHARGE = _at("battery_net_discharge_energy_j")
CHARGED = _at("battery_charged_energy_j")
MOTOR_SPEED = _at("motor_speed_rad_s")
TWIST = _at("halfshaft_twist_rad")
SHAFT_TORQUE = _at("halfshaft_torque_nm")
DAMPING_WORK = _at("driveline_damping_work_j")
LOSS_WORK = _at("motor_loss_work_j")
TEMPERATURE = _at("chamber_temperature_k")
VALVE_STATE = _at("valve_state")
PENDING = _at("solenoid_pending_s")
RESERVOIR = _at("reservoir_pressure_pa")
COMPRESSOR = _at("compressor_on")
AIR_USED = _at("air_used_kg")

#: The driver's row (``driver.Driver.row``): what ``driver_command`` reads, by name.
DRIVER_FIELDS = (
    "brake_at_s",
    "pedal",
    "pedal_rise_s",
    "lane_keep",
    "preview_time_s",
    "preview_min_m",
    "reaction_s",
    "lateral_gain",
    "wheelbase_m",
    "yaw_rate_gain_s",
    "steer_max_rad",
)
(
    D_BRAKE_AT,
    D_PEDAL,
    D_RISE,
    D_LANE_KEEP,
    D_PREVIEW_TIME,
    D_PREVIEW_MIN,
    D_REACTION,
    D_LATERAL_GAIN,
    D_WHEELBASE,
    D_YAW_RATE_GAIN,
    D_STEER_MAX,
) = range(len(DRIVER_FIELDS))
SIGHT = 4  # a sight of the lane-keeping driver: (t, e, L_p, yaw rate), flat in its buffer
FAULT = 3  # a modulator fault: (wheel, at_s, valve), flat

# Error codes of the cycle (its caller raises the exception ``plant.step`` raises).
OK, NON_FINITE, BAD_VALVE = 0, 1, 2


# --- the road and the valve check ----------------------------------------------------------


def surface_coeffs(road: Any, x_m: float, y_m: float, yaw_rad: float, bk: Any) -> Any:
    """The Burckhardt coefficients under each wheel (fl, fr, rl, rr) at this pose, on a road
    given as (kind 0 uniform / 1 split / 2 transition, coefficients a, coefficients b, at_m)."""
    kind, a, b, at_m = road
    if kind == 0:
        return a, a, a, a
    cpsi = math.cos(yaw_rad)
    spsi = math.sin(yaw_rad)
    wx = bk.wheel_x_m
    wy = bk.wheel_y_m
    out = [a, a, a, a]
    for i in range(4):
        px = x_m + wx[i] * cpsi - wy[i] * spsi
        py = y_m + wx[i] * spsi + wy[i] * cpsi
        if kind == 1:
            out[i] = a if py >= 0.0 else b
        else:
            out[i] = a if px < at_m else b
    return out[0], out[1], out[2], out[3]


def valves_valid(valve_cmd: Any) -> bool:
    """Every valve command +1, 0 or -1 (``pneumatics.check_valve_cmd``'s test)."""
    for c in valve_cmd:  # noqa: SIM110 (a loop: numba compiles no generator inside all())
        if c != 1 and c != 0 and c != -1:
            return False
    return True


# --- the driver and the modulator faults ---------------------------------------------------


def driver_command(
    t: float, vx: float, y_m: float, yaw: float, yaw_rate: float, d: Any, seen: Any, seen_at: Any
) -> tuple[float, float]:
    """(pedal travel 0..1, road-wheel steer demand) now (``driver.py`` says what the driver
    does). ``d``: the driver's row (DRIVER_FIELDS); ``seen``: the lane-keeping driver's sights,
    a ring buffer of SIGHT numbers each, with (first, count) in ``seen_at``. Called every step
    in time order."""
    brake_at = d[D_BRAKE_AT]
    rise = d[D_RISE]
    if t < brake_at:
        pedal = 0.0
    elif rise <= 0.0:
        pedal = d[D_PEDAL]
    else:
        frac = (t - brake_at) / rise
        pedal = d[D_PEDAL] * (frac if frac < 1.0 else 1.0)
    if d[D_LANE_KEEP] == 0.0:
        return pedal, 0.0
    lp = abs(vx) * d[D_PREVIEW_TIME]
    if lp < d[D_PREVIEW_MIN]:
        lp = d[D_PREVIEW_MIN]
    e = y_m + lp * math.sin(yaw)
    cap = len(seen) // SIGHT
    first, count = seen_at[0], seen_at[1]
    if count == cap:
        raise ValueError("lane_keep driver: sight buffer full")
    r = SIGHT * ((first + count) % cap)
    seen[r] = t
    seen[r + 1] = e
    seen[r + 2] = lp
    seen[r + 3] = yaw_rate
    count += 1
    # act on the latest sight at least reaction_s old (the oldest one until there is one)
    due = t - d[D_REACTION] + 1e-12
    while count > 1 and seen[SIGHT * ((first + 1) % cap)] <= due:
        first = (first + 1) % cap
        count -= 1
    seen_at[0] = first
    seen_at[1] = count
    e = seen[SIGHT * first + 1]
    lp = seen[SIGHT * first + 2]
    delta = -d[D_LATERAL_GAIN] * math.atan(2.0 * d[D_WHEELBASE] * e / (lp * lp))
    delta -= d[D_YAW_RATE_GAIN] * seen[SIGHT * first + 3]
    smax = d[D_STEER_MAX]
    return pedal, smax if delta > smax else (-smax if delta < -smax else delta)


def acting_valves(valves: Any, faults: Any, t: float) -> tuple[int, int, int, int]:
    """The valve states the modulators take at ``t`` for the commanded ``valves``: a faulty
    one's (FAULT numbers a fault: wheel, at_s, valve) from its ``at_s`` on."""
    a0, a1, a2, a3 = valves[0], valves[1], valves[2], valves[3]
    for f in range(len(faults) // FAULT):
        if t >= faults[FAULT * f + 1] - 1e-12:
            w = int(faults[FAULT * f])
            v = int(faults[FAULT * f + 2])
            if w == 0:
                a0 = v
            elif w == 1:
                a1 = v
            elif w == 2:
                a2 = v
            else:
                a3 = v
    return a0, a1, a2, a3


# --- the plant's step ----------------------------------------------------------------------


def input_error(acting: Any, torque: float, pedal: float, steer: float, dt: float) -> int:
    """OK, or why ``plant_step`` may not take these inputs (NON_FINITE before BAD_VALVE)."""
    if not (math.isfinite(torque) and math.isfinite(pedal) and math.isfinite(steer) and dt > 0.0):
        return NON_FINITE
    return OK if valves_valid(acting) else BAD_VALVE


def delay_lines(y: Any, acting: Any, p_fv: float, n_line: int, n_hose: int) -> Any:
    """(pressure at the modulators, valve commands out of the hose): the foot-valve line's dead
    time and the hose's delay, ``n_line`` and ``n_hose`` steps, as shift registers at the end of
    ``y`` (oldest first); the present foot-valve pressure ``p_fv`` and valve states go in."""
    line0 = FIXED_SIZE
    if n_line == 0:
        supply = p_fv
    else:
        supply = y[line0]
        for j in range(n_line - 1):
            y[line0 + j] = y[line0 + j + 1]
        y[line0 + n_line - 1] = p_fv
    if n_hose == 0:
        return supply, (acting[0], acting[1], acting[2], acting[3])
    h0 = FIXED_SIZE + n_line
    cmd = (int(y[h0]), int(y[h0 + 1]), int(y[h0 + 2]), int(y[h0 + 3]))
    for j in range(4 * n_hose - 4):
        y[h0 + j] = y[h0 + j + 4]
    h = h0 + 4 * n_hose - 4
    for j in range(4):
        y[h + j] = acting[j]
    return supply, cmd


def _actuators(
    y: Any,
    acting: Any,
    torque: float,
    pedal: float,
    steer_cmd: float,
    dt: float,
    n_line: int,
    n_hose: int,
    consts: Any,
) -> Any:
    """The step's first part: the driver's inputs (steering system, foot valve, the line's
    dead time), the modulators (the hose's delay, the solenoids), the chambers and the reservoir
    they draw from, the battery's limits and the motor's torque (within the envelope before and
    after the lag). Their state is written in place (nothing after reads it); returns (road-
    wheel angle, brake torque capacities, motor torque, OCV, charge and discharge limits)."""
    bk, _, pk, mk, ek, _ = consts
    chambers = (y[CHAMBER], y[CHAMBER + 1], y[CHAMBER + 2], y[CHAMBER + 3])
    temps = (y[TEMPERATURE], y[TEMPERATURE + 1], y[TEMPERATURE + 2], y[TEMPERATURE + 3])
    v = VALVE_STATE
    vstate0 = (int(y[v]), int(y[v + 1]), int(y[v + 2]), int(y[v + 3]))
    q = PENDING
    pending0 = (y[q], y[q + 1], y[q + 2], y[q + 3], y[q + 4], y[q + 5], y[q + 6], y[q + 7])

    steer = steering_angle_rad(y[STEER], steer_cmd, dt, bk)
    pedal = 1.0 if pedal > 1.0 else (0.0 if pedal < 0.0 else pedal)
    p_fv = foot_valve_pressure_pa(pedal, y[RESERVOIR], pk)
    supply, cmd = delay_lines(y, acting, p_fv, n_line, n_hose)
    vstate, pending = modulator_valves(vstate0, cmd, pending0, dt, pk)
    pres, temp, tcap, drawn = brake_circuit(chambers, temps, vstate, supply, dt, pk)
    p_res, comp_on = reservoir(y[RESERVOIR], y[COMPRESSOR] != 0.0, drawn, dt, pk)

    soc, w_m = y[SOC], y[MOTOR_SPEED]
    ocv = open_circuit_voltage_v(soc, ek.ocv_table_v)
    p_chg, p_dis = power_limits_w(ocv, soc, ek)
    t_regen, t_drive = torque_limits_nm(w_m, p_chg, p_dis, mk)
    tm = shaft_torque_nm(y[MOTOR_TORQUE], torque, w_m, t_regen, t_drive, dt, mk)

    y[STEER] = steer
    y[PEDAL] = pedal
    y[FOOT_VALVE] = p_fv
    for j in range(4):
        y[CHAMBER + j] = pres[j]
        y[TEMPERATURE + j] = temp[j]
        y[VALVE_STATE + j] = vstate[j]
    for j in range(8):
        y[PENDING + j] = pending[j]
    y[RESERVOIR] = p_res
    y[COMPRESSOR] = 1.0 if comp_on else 0.0
    y[AIR_USED] = y[AIR_USED] + drawn
    y[MOTOR_TORQUE] = tm
    return steer, tcap, tm, ocv, p_chg, p_dis


def plant_step(
    y: Any,
    acting: Any,
    torque: float,
    pedal: float,
    steer_cmd: float,
    dt: float,
    n_line: int,
    n_hose: int,
    consts: Any,
    road: Any,
) -> None:
    """One plant step of state ``y`` in place (inputs checked by ``input_error`` before).
    ``consts``: (body, tyre, pneumatic, motor, battery, driveline) constants; ``road``: as
    ``surface_coeffs`` reads it."""
    bk, tk, _, mk, ek, dk = consts
    x_m, y_m, yaw = y[X_M], y[Y_M], y[YAW]
    vx, vy, yr = y[VX], y[VY], y[YAW_RATE]
    om0, om1, om2, om3 = om = (y[OMEGA], y[OMEGA + 1], y[OMEGA + 2], y[OMEGA + 3])
    lr = (y[RELAXED_SLIP], y[RELAXED_SLIP + 1], y[RELAXED_SLIP + 2], y[RELAXED_SLIP + 3])
    w_m = y[MOTOR_SPEED]
    twist0 = (y[TWIST], y[TWIST + 1])
    soc = y[SOC]
    steer, tcap, tm, ocv, p_chg, p_dis = _actuators(
        y, acting, torque, pedal, steer_cmd, dt, n_line, n_hose, consts
    )

    # --- tyres at the old state
    cd = math.cos(steer)
    sd = math.sin(steer)
    fz = normal_loads_n(y[AX], y[AY], bk)
    vl, vt = contact_velocities_mps(vx, vy, yr, cd, sd, bk)
    c0, c1, c2, c3 = surface_coeffs(road, x_m, y_m, yaw, bk)
    ky = tk.lateral_slip_scale
    fxb0, fy0, dmp0, kv0, rx0 = tyre_forces(vl[0], vt[0], om0, lr[0], fz[0], ky[0], c0, dt, tk)
    fxb1, fy1, dmp1, kv1, rx1 = tyre_forces(vl[1], vt[1], om1, lr[1], fz[1], ky[1], c1, dt, tk)
    fxb2, fy2, dmp2, kv2, rx2 = tyre_forces(vl[2], vt[2], om2, lr[2], fz[2], ky[2], c2, dt, tk)
    fxb3, fy3, dmp3, kv3, rx3 = tyre_forces(vl[3], vt[3], om3, lr[3], fz[3], ky[3], c3, dt, tk)

    # --- wheel spin (implicit in the tyre force, the brake and the rolling resistance moment)
    jw = bk.wheel_inertia_kg_m2
    mrr = rolling_resistance_moments_nm(fz, tk)
    fcap = (tcap[0] + mrr[0], tcap[1] + mrr[1], tcap[2] + mrr[2], tcap[3] + mrr[3])
    n0, tb0 = free_wheel_spin(om0, jw[0], dmp0, fxb0, fcap[0], dt, bk)
    n1, tb1 = free_wheel_spin(om1, jw[1], dmp1, fxb1, fcap[1], dt, bk)
    i_dl = dk.ratio
    nc, twist, n2, n3, tb2, tb3, t_shaft = driven_axle_spin(
        w_m / i_dl, twist0, om2, om3, dmp2, dmp3, fxb2, fxb3, fcap[2], fcap[3], tm, dt, dk
    )

    # --- tyre forces applied at the new wheel speeds, relaxed slips
    f0, l0 = applied_tyre_force(fxb0, dmp0, rx0, n0 - om0, tk)
    f1, l1 = applied_tyre_force(fxb1, dmp1, rx1, n1 - om1, tk)
    f2, l2 = applied_tyre_force(fxb2, dmp2, rx2, n2 - om2, tk)
    f3, l3 = applied_tyre_force(fxb3, dmp3, rx3, n3 - om3, tk)
    fw = (f0, f1, f2, f3)
    fy = (fy0, fy1, fy2, fy3)

    # --- body: v_x implicit in the tyre forces, then the forces it implies, then the motion
    drag = air_drag_n(vx, bk)
    sfx0 = body_frame_forces(fw, fy, cd, sd, bk)[0]
    kv = (kv0, kv1, kv2, kv3)
    vx1 = longitudinal_speed_mps(vx, vy, yr, sfx0, kv, drag, cd, dt, bk)
    dvx = vx1 - vx
    fx = (f0 + kv0 * dvx, f1 + kv1 * dvx, f2 + kv2 * dvx, f3 + kv3 * dvx)  # linear in v_x
    sfx, sfy, mz = body_frame_forces(fx, fy, cd, sd, bk)
    m = bk.mass_kg
    res_app = sfx + m * vy * yr - m * dvx / dt  # air drag actually applied (against +x)
    x1, y1, yaw1, vy1, yr1, vxm, vym, yrm = planar_motion(
        x_m, y_m, yaw, vx, vy, yr, vx1, sfy, mz, dt, bk
    )

    # --- energy integrals (mid-step velocities close the discrete balance) and battery
    om_new = (n0, n1, n2, n3)
    tb, t_roll = wheel_friction_split_nm((tb0, tb1, tb2, tb3), tcap)
    w_brake, w_slip = friction_powers_w(om, om_new, tb, fw, sfx, sfy, mz, vxm, vym, yrm, bk)
    w_m1 = nc * i_dl
    w_m_mid = 0.5 * (w_m + w_m1)
    p_shaft = tm * w_m_mid
    # driveline losses = power into the half-shafts - their spring energy's rise
    d_mid = w_m_mid / i_dl - 0.25 * (om2 + n2 + om3 + n3)
    e_damp = dt * 2.0 * t_shaft * d_mid - shaft_energy_j(twist, dk) + shaft_energy_j(twist0, dk)
    p_el = electrical_power_w(p_shaft, tm, w_m_mid, mk)
    soc1, volt, cur = battery_step(soc, ocv, p_el, p_chg, p_dis, dt, ek)
    p_term = volt * cur

    # --- the new state
    y[T_S] = y[T_S] + dt
    y[X_M] = x1
    y[Y_M] = y1
    y[YAW] = yaw1
    y[VX] = vx1
    y[VY] = vy1
    y[YAW_RATE] = yr1
    y[AX] = (sfx - res_app) / m
    y[AY] = sfy / m
    y[RELAXED_SLIP] = l0
    y[RELAXED_SLIP + 1] = l1
    y[RELAXED_SLIP + 2] = l2
    y[RELAXED_SLIP + 3] = l3
    for j in range(4):
        y[OMEGA + j] = om_new[j]
        y[FX + j] = fx[j]
        y[FY + j] = fy[j]
        y[FZ + j] = fz[j]
        y[PNEUMATIC_TORQUE + j] = tb[j]
    y[MOTOR_ANGLE] = y[MOTOR_ANGLE] + dt * w_m_mid
    y[SOC] = soc1
    y[VOLTAGE] = volt
    y[CURRENT] = cur
    y[BRAKE_WORK] = y[BRAKE_WORK] + dt * w_brake
    y[SLIP_WORK] = y[SLIP_WORK] + dt * w_slip
    y[SHAFT_WORK] = y[SHAFT_WORK] + dt * p_shaft
    y[DRAG_WORK] = y[DRAG_WORK] + dt * res_app * vxm
    y[ROLLING_WORK] = y[ROLLING_WORK] + dt * rolling_power_w(om, om_new, t_roll)
    y[NET_DISCHARGE] = y[NET_DISCHARGE] + dt * p_term
    y[CHARGED] = y[CHARGED] + (-dt * p_term if p_term < 0.0 else 0.0)
    y[MOTOR_SPEED] = w_m1
    y[TWIST] = twist[0]
    y[TWIST + 1] = twist[1]
    y[SHAFT_TORQUE] = t_shaft
    y[DAMPING_WORK] = y[DAMPING_WORK] + e_damp
    y[LOSS_WORK] = y[LOSS_WORK] + dt * (p_el - p_shaft)


# --- the cycle: steps with the driver and the faults ---------------------------------------


def cycle(
    x: Any,
    y: Any,
    err: Any,
    valves: Any,
    torque: float,
    t0: float,
    dt: float,
    n_steps: int,
    n_line: int,
    n_hose: int,
    consts: Any,
    road: Any,
    faults: Any,
    driver: Any,
    seen: Any,
    seen_at: Any,
) -> int:
    """``n_steps`` plant steps from state ``x`` into ``y`` with the commands held.

    Returns OK, or an error code with (step, acting valves, torque, pedal, steer) in ``err`` and
    ``y`` left incomplete. ``faults``: the modulator faults (``acting_valves``); ``driver``,
    ``seen``, ``seen_at``: as ``driver_command`` reads them."""
    for j in range(len(x)):
        y[j] = x[j]
    for k in range(n_steps):
        t = t0 + k * dt
        pedal, steer = driver_command(t, y[VX], y[Y_M], y[YAW], y[YAW_RATE], driver, seen, seen_at)
        acting = acting_valves(valves, faults, t)
        code = input_error(acting, torque, pedal, steer, dt)
        if code != OK:
            err[0] = k
            for j in range(4):
                err[1 + j] = acting[j]
            err[5] = torque
            err[6] = pedal
            err[7] = steer
            return code
        plant_step(y, acting, torque, pedal, steer, dt, n_line, n_hose, consts, road)
    return OK


# --- the Python side: PlantState <-> flat state, the road's tuple ------------------------------


def flatten(s: PlantState, n_line: int, n_hose: int) -> list:
    """The state as the cycle holds it; the delay lines rebuilt full of the present value (the
    foot valve's pressure, the acting valve states) when their length does not fit the step (the
    first step, a new dt)."""
    out: list = []
    for name, v in zip(PlantState._fields, s, strict=True):
        if name in BUFFERS:
            continue
        if type(v) is tuple:
            out.extend(v)
        else:
            out.append(v)
    line = s.line_pressure_pa
    if len(line) != n_line:
        line = (s.foot_valve_pressure_pa,) * n_line
    hose = s.valve_cmd_line
    if len(hose) != 4 * n_hose:
        hose = tuple(s.valve_state) * n_hose
    out.extend(line)
    out.extend(hose)
    return out


def _unflatten_source() -> str:
    """Straight-line Python for ``unflatten``, written once at import from OFFSETS."""
    items = []
    for name in PlantState._fields:
        if name == "line_pressure_pa":
            items.append(f"tuple(v[{FIXED_SIZE}:{FIXED_SIZE} + n_line])")
            continue
        if name == "valve_cmd_line":
            items.append(f"tuple([int(c) for c in v[{FIXED_SIZE} + n_line:]])")
            continue
        i, n = OFFSETS[name]
        if n == 0:
            items.append(f"v[{i}] != 0.0" if name in BOOL_FIELDS else f"v[{i}]")
        else:
            parts = [f"int(v[{j}])" if name in INT_FIELDS else f"v[{j}]" for j in range(i, i + n)]
            items.append("(" + ", ".join(parts) + ",)")
    return "def unflatten(v, n_line):\n    return _new(PlantState, (" + ", ".join(items) + "))\n"


_namespace: dict[str, Any] = {"_new": tuple.__new__, "PlantState": PlantState}
exec(_unflatten_source(), _namespace)
unflatten = _namespace["unflatten"]
unflatten.__doc__ = (
    "The ``PlantState`` of a flat state (a list; ``flatten``'s inverse, with the field types)."
)


def road_tuple(road: Any) -> tuple[int, tuple, tuple, float]:
    """A ``road.Road`` as ``surface_coeffs`` reads it: (kind 0 uniform / 1 split / 2 transition,
    Burckhardt coefficients of a, of b, at_m), all floats (one compiled signature for every
    road: an int coefficient, ice's c3 = 0, computes the same)."""
    kind = {"uniform": 0, "split": 1, "transition": 2}[road.kind]
    a = tuple(float(c) for c in road.a.burckhardt)
    b = tuple(float(c) for c in road.b.burckhardt)
    return kind, a, b, float(road.at_m)
