"""Pneumatic brake per wheel: foot valve, line dead time, modulator valve, chamber, brake torque.

Pressures are gauge (0 = atmosphere) in names ending ``_pa`` and absolute in names ending
``_abs_pa`` (the orifice and the chamber balance work in absolute pressure). Valve commands:
+1 inflate (chamber <-> delayed foot-valve line), 0 hold, -1 exhaust (chamber -> atmosphere),
= ebus_msgs_py.constants VALVE_INFLATE, VALVE_HOLD, VALVE_EXHAUST. Mass flow is positive from
the upstream (higher) pressure to the downstream one. Brake torque is positive braking.

Orifice (compressible, isentropic): mdot = C_d A p_up psi(p_down / p_up) with
    psi(pr) = sqrt(2 gamma / ((gamma - 1) R T) (pr^(2/gamma) - pr^((gamma+1)/gamma)))
above the critical ratio pr* = (2 / (gamma + 1))^(gamma / (gamma - 1)) and the choked
psi* = sqrt(gamma / (R T)) (2 / (gamma + 1))^((gamma + 1) / (2 (gamma - 1))) at or below it.
Chamber (constant volume, adiabatic walls; P and T_c are the state): filling with supply air at
T_s, dP/dt = gamma R T_s / V * mdot and m = P V / (R T_c); emptying, the remaining air expands
isentropically, T_c ~ P^((gamma-1)/gamma), dP/dt = -gamma R T_c / V * mdot. HOLD keeps mass and
temperature.

Modulator valve: two solenoids (hold and exhaust) whose armatures follow their coils after the
pull-in / drop-out delays, behind the hose's transport delay; INFLATE is the de-energised state.
Supply: a service reservoir feeds the foot valve (output min(pedal demand, reservoir)) and every
chamber inflow; a compressor with governor hysteresis refills it. Air is counted in normal
litres (DIN 1343: 1.01325 bar, 0 C). Details and sources: docs/MODELS.md, "Modulator valves and the air supply".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ebus_msgs_py.constants import VALVE_EXHAUST, VALVE_HOLD, VALVE_INFLATE

if TYPE_CHECKING:
    from .params import PlantParams

Quad = tuple[float, float, float, float]

NORMAL_PRESSURE_ABS_PA = 101325.0  # DIN 1343 normal conditions (the unit "normal litre")
NORMAL_TEMPERATURE_K = 273.15
_EPS_S = 1e-9  # time comparisons of the solenoid delays (sums of plant steps)


@dataclass(frozen=True, slots=True)
class PneumaticConsts:
    """Per-parameter-set constants of the brake circuit (built once by ``pneumatic_consts``)."""

    atmospheric_pressure_abs_pa: float
    threshold_pressure_pa: float  # chamber gauge pressure below which the brake gives no torque
    full_pedal_pressure_pa: float  # foot-valve gauge pressure at full pedal
    line_dead_time_s: float
    substeps: int  # explicit Euler sub-steps of the chamber balance per plant step
    dp_dm_pa_per_kg: float  # gamma R T / V
    inflate_flow_area_m2: float  # C_d A of the inflate path
    exhaust_flow_area_m2: float  # C_d A of the exhaust path
    critical_pressure_ratio: float  # pr*
    choked_flow_function_s_per_m: float  # psi*
    subsonic_flow_coefficient_s_per_m: float  # sqrt(2 gamma / ((gamma - 1) R T))
    inv_gamma: float  # 1 / gamma
    brake_gain_nm_per_pa: Quad  # K_b per wheel as built (fl, fr, rl, rr)
    supply_temperature_k: float  # T_s of the reservoir, line and inflowing air
    isentropic_exponent: float  # (gamma - 1) / gamma
    solenoid_pull_in_s: float
    solenoid_drop_out_s: float
    modulator_line_delay_s: float
    chamber_mass_kg_per_pa: float  # V / (R T_s): chamber air mass per Pa at T_s
    reservoir_pa_per_kg: float  # R T_s / V_res
    reservoir_initial_pressure_pa: float
    compressor_cut_in_pressure_pa: float
    compressor_cut_out_pressure_pa: float
    compressor_mass_flow_kg_s: float
    normal_litres_per_kg: float


def pneumatic_consts(p: PlantParams) -> PneumaticConsts:
    g = p.brake_air_heat_capacity_ratio
    rt = p.brake_air_gas_constant_j_kg_k * p.brake_air_temperature_k
    cd = p.brake_valve_discharge_coefficient
    return PneumaticConsts(
        atmospheric_pressure_abs_pa=p.brake_atmospheric_pressure_abs_pa,
        threshold_pressure_pa=p.brake_threshold_pressure_pa,
        full_pedal_pressure_pa=p.brake_full_pedal_pressure_pa,
        line_dead_time_s=p.brake_line_dead_time_s,
        substeps=p.solver_pneumatic_substeps,
        dp_dm_pa_per_kg=g * rt / p.brake_chamber_volume_m3,
        inflate_flow_area_m2=cd * p.brake_valve_inflate_area_m2,
        exhaust_flow_area_m2=cd * p.brake_valve_exhaust_area_m2,
        critical_pressure_ratio=(2.0 / (g + 1.0)) ** (g / (g - 1.0)),
        choked_flow_function_s_per_m=math.sqrt(g / rt)
        * (2.0 / (g + 1.0)) ** ((g + 1.0) / (2.0 * (g - 1.0))),
        subsonic_flow_coefficient_s_per_m=math.sqrt(2.0 * g / ((g - 1.0) * rt)),
        inv_gamma=1.0 / g,
        brake_gain_nm_per_pa=p.brake_gain_nm_per_pa,
        supply_temperature_k=p.brake_air_temperature_k,
        isentropic_exponent=(g - 1.0) / g,
        solenoid_pull_in_s=p.brake_solenoid_pull_in_s,
        solenoid_drop_out_s=p.brake_solenoid_drop_out_s,
        modulator_line_delay_s=p.brake_modulator_line_delay_s,
        chamber_mass_kg_per_pa=p.brake_chamber_volume_m3 / rt,
        reservoir_pa_per_kg=rt / p.brake_reservoir_volume_m3,
        reservoir_initial_pressure_pa=p.brake_reservoir_initial_pressure_pa,
        compressor_cut_in_pressure_pa=p.brake_compressor_cut_in_pressure_pa,
        compressor_cut_out_pressure_pa=p.brake_compressor_cut_out_pressure_pa,
        compressor_mass_flow_kg_s=p.brake_compressor_free_air_flow_m3_s
        * p.brake_atmospheric_pressure_abs_pa
        / rt,
        normal_litres_per_kg=1000.0
        * p.brake_air_gas_constant_j_kg_k
        * NORMAL_TEMPERATURE_K
        / NORMAL_PRESSURE_ABS_PA,
    )


def foot_valve_pressure_pa(pedal: float, reservoir_pa: float, k: PneumaticConsts) -> float:
    """Foot-valve (driver) gauge pressure for pedal travel 0..1: linear up to full pedal, and
    never above its supply, the reservoir's gauge pressure ``reservoir_pa``."""
    demand = pedal * k.full_pedal_pressure_pa
    return demand if demand < reservoir_pa else reservoir_pa


def delay_steps(delay_s: float, dt_s: float) -> int:
    """A dead time in whole steps of ``dt_s`` (rounded to the nearest)."""
    return int(delay_s / dt_s + 0.5)


def flow_function_s_per_m(pressure_ratio: float, k: PneumaticConsts) -> float:
    """psi(p_down / p_up) of the orifice equation (module docstring), s/m; ratio in (0, 1]."""
    if pressure_ratio <= k.critical_pressure_ratio:
        return k.choked_flow_function_s_per_m
    # pr^(2/gamma) - pr^((gamma+1)/gamma) = q (q - pr) with q = pr^(1/gamma): one power, not two
    q = pressure_ratio**k.inv_gamma
    d = q * (q - pressure_ratio)
    return k.subsonic_flow_coefficient_s_per_m * math.sqrt(d) if d > 0.0 else 0.0


def orifice_mass_flow_kg_s(
    flow_area_m2: float, p_up_abs_pa: float, p_down_abs_pa: float, k: PneumaticConsts
) -> float:
    """Mass flow (kg/s, >= 0) from p_up to p_down through C_d A = ``flow_area_m2``."""
    if p_down_abs_pa >= p_up_abs_pa:
        return 0.0
    return flow_area_m2 * p_up_abs_pa * flow_function_s_per_m(p_down_abs_pa / p_up_abs_pa, k)


def modulator_chamber(
    chamber_pa: float,
    chamber_temperature_k: float,
    valve_state: int,
    line_pa: float,
    dt_s: float,
    k: PneumaticConsts,
) -> tuple[float, float, float]:
    """(chamber gauge pressure, temperature K, mass drawn from the line kg) after dt_s under one
    valve state (ValueError if not +1/0/-1).

    Inflate opens the chamber to the line (``line_pa``), exhaust to the atmosphere, through
    their C_d A; explicit Euler over ``k.substeps`` sub-steps, never past the source pressure.
    The air mass is carried as theta = T_c / T_s: filling adds dm = dP / (gamma R T_s / V) at
    T_s (the exact discrete energy balance), emptying expands the air left isentropically
    (theta ~ P^((gamma-1)/gamma), exact for any pressure path). Air flowing back into the line
    (pedal released) vents through the foot valve: it is not drawn (nor returned).
    """
    p_atm = k.atmospheric_pressure_abs_pa
    pc = chamber_pa + p_atm
    if valve_state == VALVE_INFLATE:
        src = line_pa + p_atm
        area = k.inflate_flow_area_m2
    elif valve_state == VALVE_EXHAUST:
        src = p_atm
        area = k.exhaust_flow_area_m2
    elif valve_state == VALVE_HOLD:
        return pc - p_atm, chamber_temperature_k, 0.0
    else:  # a constant message: the compiled plant (ebus_plant.compiled) raises it too
        raise ValueError("valve_cmd: a valve state must be +1 inflate, 0 hold, -1 exhaust")
    if pc == src:
        return pc - p_atm, chamber_temperature_k, 0.0
    theta = chamber_temperature_k / k.supply_temperature_k
    # dP per (p_up psi): gamma R T_s / V * dt_sub * C_d A (grouped so, for bit-identical results)
    gain = k.dp_dm_pa_per_kg * dt_s / k.substeps * area
    if src > pc:  # filling: the source is upstream, its air at T_s
        mu = pc / theta  # chamber mass as a pressure at T_s (m R T_s / V)
        pc0 = pc
        for _ in range(k.substeps):
            pc += gain * src * flow_function_s_per_m(pc / src, k)
            if pc >= src:
                pc = src
                break
        mu += (pc - pc0) * k.inv_gamma
        return (
            pc - p_atm,
            k.supply_temperature_k * pc / mu,
            (pc - pc0) * k.inv_gamma * k.chamber_mass_kg_per_pa,
        )
    pc0 = pc
    for _ in range(k.substeps):  # emptying: the chamber is upstream, its air at T_c
        th = theta * (pc / pc0) ** k.isentropic_exponent
        pc -= gain * math.sqrt(th) * pc * flow_function_s_per_m(src / pc, k)
        if pc <= src:
            pc = src
            break
    return pc - p_atm, chamber_temperature_k * (pc / pc0) ** k.isentropic_exponent, 0.0


def solenoid_armature(
    armature_on: bool,
    coil_on: bool,
    pending_s: float,
    dt_s: float,
    delay_on_s: float,
    delay_off_s: float,
) -> tuple[bool, float]:
    """(armature position, time its coil has disagreed with it) at the start of the next step.

    The armature follows the coil once the coil has disagreed for the pull-in (``delay_on_s``)
    or drop-out (``delay_off_s``) delay; a coil back at the armature's position resets the count.
    """
    if coil_on == armature_on:
        return armature_on, 0.0
    if pending_s + _EPS_S >= (delay_on_s if coil_on else delay_off_s):
        return coil_on, 0.0
    return armature_on, pending_s + dt_s


def check_valve_cmd(valve_cmd: tuple[int, int, int, int]) -> None:
    """Raise ValueError naming the command unless every entry is +1, 0 or -1."""
    for c in valve_cmd:
        if c != VALVE_INFLATE and c != VALVE_HOLD and c != VALVE_EXHAUST:
            raise ValueError(
                f"valve_cmd {tuple(valve_cmd)!r}: must be +1 inflate, 0 hold, -1 exhaust"
            )


def modulator_valve(
    valve_state: int,
    valve_cmd: int,
    hold_pending_s: float,
    exhaust_pending_s: float,
    dt_s: float,
    k: PneumaticConsts,
) -> tuple[int, float, float]:
    """(valve state acting over this step, hold and exhaust solenoid pending times) for the
    command ``valve_cmd`` reaching the solenoids now (checked by ``check_valve_cmd``)."""
    pull, drop = k.solenoid_pull_in_s, k.solenoid_drop_out_s
    hold_on, hold_s = solenoid_armature(
        valve_state != VALVE_INFLATE, valve_cmd != VALVE_INFLATE, hold_pending_s, dt_s, pull, drop
    )
    exh_on, exh_s = solenoid_armature(
        valve_state == VALVE_EXHAUST,
        valve_cmd == VALVE_EXHAUST,
        exhaust_pending_s,
        dt_s,
        pull,
        drop,
    )
    state = VALVE_EXHAUST if exh_on else (VALVE_HOLD if hold_on else VALVE_INFLATE)
    return state, hold_s, exh_s


def modulator_valves(
    valve_state: tuple[int, int, int, int],
    valve_cmd: tuple[int, int, int, int],
    pending_s: tuple[float, ...],
    dt_s: float,
    k: PneumaticConsts,
) -> tuple[tuple[int, int, int, int], tuple[float, ...]]:
    """The four modulators' ``modulator_valve``; ``pending_s`` = (hold, exhaust) per wheel."""
    ps = pending_s
    v0, h0, e0 = modulator_valve(valve_state[0], valve_cmd[0], ps[0], ps[1], dt_s, k)
    v1, h1, e1 = modulator_valve(valve_state[1], valve_cmd[1], ps[2], ps[3], dt_s, k)
    v2, h2, e2 = modulator_valve(valve_state[2], valve_cmd[2], ps[4], ps[5], dt_s, k)
    v3, h3, e3 = modulator_valve(valve_state[3], valve_cmd[3], ps[6], ps[7], dt_s, k)
    return (v0, v1, v2, v3), (h0, e0, h1, e1, h2, e2, h3, e3)


def reservoir(
    reservoir_pa: float, compressor_on: bool, drawn_kg: float, dt_s: float, k: PneumaticConsts
) -> tuple[float, bool]:
    """(reservoir gauge pressure, compressor running) after drawing ``drawn_kg`` over dt_s.

    Isothermal tank at T_s: dP = R T_s / V_res * (compressor mass flow * dt - drawn). The
    governor starts the compressor below cut-in and stops it at cut-out (hysteresis).
    """
    added = k.compressor_mass_flow_kg_s * dt_s if compressor_on else 0.0
    p = reservoir_pa + k.reservoir_pa_per_kg * (added - drawn_kg)
    if p < 0.0:
        p = 0.0  # a drained tank (the foot valve passes at most the reservoir's pressure)
    if compressor_on and p >= k.compressor_cut_out_pressure_pa:
        return k.compressor_cut_out_pressure_pa, False
    if not compressor_on and p < k.compressor_cut_in_pressure_pa:
        return p, True
    return p, compressor_on


def brake_torque_nm(gain_nm_per_pa: float, chamber_pa: float, k: PneumaticConsts) -> float:
    """Brake torque capacity (braking positive): K_b * max(P - P_threshold, 0)."""
    p_thr = k.threshold_pressure_pa
    return gain_nm_per_pa * (chamber_pa - p_thr) if chamber_pa > p_thr else 0.0


def brake_circuit(
    chamber_pa: Quad,
    chamber_temperature_k: Quad,
    valve_state: tuple[int, int, int, int],
    line_pa: float,
    dt_s: float,
    k: PneumaticConsts,
) -> tuple[Quad, Quad, Quad, float]:
    """(chamber gauge pressures, temperatures K, brake torque capacities N m, mass drawn kg) of
    the four wheels after dt_s under the valve states acting (``modulator_valves``).

    All modulators are fed by the same (delayed) foot-valve line pressure ``line_pa``.
    """
    ch = chamber_pa
    tc = chamber_temperature_k
    cmd = valve_state
    check_valve_cmd(cmd)
    p0, t0, m0 = modulator_chamber(ch[0], tc[0], cmd[0], line_pa, dt_s, k)
    p1, t1, m1 = modulator_chamber(ch[1], tc[1], cmd[1], line_pa, dt_s, k)
    p2, t2, m2 = modulator_chamber(ch[2], tc[2], cmd[2], line_pa, dt_s, k)
    p3, t3, m3 = modulator_chamber(ch[3], tc[3], cmd[3], line_pa, dt_s, k)
    kb = k.brake_gain_nm_per_pa
    return (
        (p0, p1, p2, p3),
        (t0, t1, t2, t3),
        (
            brake_torque_nm(kb[0], p0, k),
            brake_torque_nm(kb[1], p1, k),
            brake_torque_nm(kb[2], p2, k),
            brake_torque_nm(kb[3], p3, k),
        ),
        m0 + m1 + m2 + m3,
    )
