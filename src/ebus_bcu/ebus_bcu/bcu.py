"""The brake control unit's pure step: estimation, ABS per wheel, torque allocation, fail-safe.

``step(state, inputs, params) -> (state, outputs)`` runs one control cycle (``params.cycle_s``,
10 ms). No rclpy: the BCU node and the batch engine call this very function.

Conventions: wheel order fl, fr, rl, rr; wheel brake torque positive = braking; motor shaft
torque positive = driving, negative = regenerative braking; slip positive in braking; pressures
gauge. The motor acts on the rear wheels through an open differential: a shaft torque T gives
-T i / 2 of braking torque at each rear wheel (i = ``driveline_ratio``).

F_x in T_steady (``fx_estimator``). DESIGN asks for F_x "from measured deceleration and load".
Two readings are implemented and were measured on the plant (R13 stops, 55 km/h):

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

Strategies (``params.strategy``):

- ``proposed`` (the paper): per wheel the phase-plane T_opt = T_steady + T_dyna
  (phase_plane.py). Rear: the motor delivers the common part of the two rear T_dyna within the
  MCU's envelope and the VCU's regen allowance; the pneumatic brake tracks T_steady plus the
  rear wheels' difference from the common part plus whatever the motor could not deliver.
  Front: pneumatic only, target T_opt.
- ``proposed_plus``: proposed and two documented additions: (a) a fixed regen bias: the motor
  takes ``regen_bias_nm`` (shaft) of the rear steady torque off the pneumatic brake, so it
  regenerates while it modulates; (b) an adaptive de-bias of T_steady: the low-passed T_dyna of
  each wheel (time constant ``bias_adapt_tau_s``) is moved into its steady target. When T_steady
  is overestimated (mass, load share, lagging pneumatic) T_dyna is negative on average and the
  motor of ``proposed`` drives; (b) learns that error so T_dyna averages to zero.
- ``friction_only`` (commercial practice): rule-based pneumatic ABS on all wheels (wheel decel
  and slip thresholds: hold, release, hold, stepped reapply); regen blending outside ABS, ramped
  out when a rear wheel's slip passes ``regen_pre_abs_slip``; zero regen request the moment any
  wheel is in ABS, and no regen again until the pedal is released.
- ``regen_only``: rear ABS by the motor alone (PID on the higher rear slip, conditional
  integration against windup); the rear friction brake keeps the driver demand minus the regen
  share frozen at ABS entry, unmodulated; a lock guard vents a rear chamber only above
  ``rb_lock_slip`` (the legal safety net). The front has no motor: rule-based pneumatic ABS.
- ``no_abs``: reference: every valve inflates (driver pressure through), no motor request.

Normal braking (no ABS on a wheel): series regen blending: the motor brakes the rear axle first,
up to the smaller of the VCU allowance and the MCU's available regen torque, and never more than
the rear pneumatic demand (the foot-valve pressure's torque); the rear chambers are held below the
foot-valve pressure by the regen share. Front: foot-valve pressure.

Fail-safe: an MCU status that is missing, stale or corrupt (``mcu_valid`` False, from the E2E
checker) or reports a request fault (FaultFlags bits 0-2), or a VCU frame that is invalid, sets
the regen request to 0 and switches to ``friction_only`` in the same cycle (so within the E2E
timeout of 3 cycles); leaving the fallback needs ``mcu_recovery_s`` of valid frames and no wheel
in ABS. A wheel-speed sensor judged implausible (estimation.check_sensor) is excluded for good;
its wheel takes the slip and acceleration of its axle partner and a pressure target of
``sensor_fault_pressure_ratio`` times the partner's brake torque (select-low with one sensor
left: below the partner, so an unseen wheel that locked before the exclusion unlocks); with both
sensors of an axle gone that axle gets the driver pressure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ebus_bcu import estimation as est
from ebus_bcu.params import STRATEGY_CODE, BcuParams
from ebus_bcu.phase_plane import effective_rate_1_s, phase_plane_torque
from ebus_bcu.pressure import (
    VALVE_EXHAUST,
    VALVE_HOLD,
    VALVE_INFLATE,
    ValveState,
    command,
    valve_for_target,
)

N_WHEELS = 4
REAR = (2, 3)
MCU_REQUEST_FAULT_BITS = 0b0111  # FaultFlags bit0 timeout, bit1 E2E, bit2 out of range
REQUEST_NONE, REQUEST_REGEN_BLEND, REQUEST_ABS = 0, 1, 2
# Rule-based ABS phases (friction_only and the front of regen_only)
RB_NORMAL, RB_HOLD, RB_RELEASE, RB_HOLD_ACCEL, RB_REAPPLY = 0, 1, 2, 3, 4
PRESSURE_REACHED_PA = 10e3  # reapply counts as "at supply" within this of the foot valve

F4 = tuple[float, float, float, float]
B4 = tuple[bool, bool, bool, bool]
I4 = tuple[int, int, int, int]


@dataclass(frozen=True)
class BcuInputs:
    """Everything the BCU reads in one cycle (I/O lines and decoded, E2E-checked CAN frames).

    Validity flags come from ebus_msgs_py.canbus.CanReceiver: E2E OK and not timed out.
    """

    t_s: float
    wheel_speed_rad_s: F4
    chamber_pressure_pa: F4
    foot_valve_pressure_pa: float
    accel_x_mps2: float  # body longitudinal acceleration, negative when braking
    yaw_rate_rps: float
    # VCU_BrakeDemand
    pedal_travel: float = 0.0  # 0..1
    demand_decel_mps2: float = 0.0
    vehicle_mode: int = 0  # 0 drive, 1 brake, 2 standstill
    vcu_demand_valid: bool = False
    # VCU_RegenAllowance
    regen_allowance_nm: float = 0.0  # motor shaft, magnitude >= 0
    regen_enable: bool = False
    regen_allowance_valid: bool = False
    # MCU_Status
    mcu_actual_torque_nm: float = 0.0  # shaft, + drives
    mcu_motor_speed_rad_s: float = 0.0
    mcu_avail_regen_nm: float = 0.0  # magnitude
    mcu_avail_drive_nm: float = 0.0  # magnitude
    mcu_fault_flags: int = 0
    mcu_valid: bool = False


@dataclass(frozen=True)
class BcuOutputs:
    """What the BCU commands in one cycle, plus debug signals worth recording."""

    valve_cmd: I4
    motor_torque_request_nm: float  # shaft, + drives, - regen
    request_mode: int  # 0 none, 1 regen blend, 2 ABS
    abs_active: B4
    fallback_active: bool
    fault_mcu: bool
    fault_vcu: bool
    fault_sensor_mask: int  # bit i = wheel i (fl, fr, rl, rr) excluded
    strategy: str  # the strategy in effect this cycle (friction_only in fallback)
    v_ref_mps: float
    mass_estimate_kg: float
    slip: F4
    wheel_accel_mps2: F4
    t_steady_nm: F4
    t_dyna_nm: F4
    pressure_target_pa: F4


def _f4(v: float = 0.0) -> F4:
    return (v, v, v, v)


@dataclass(frozen=True)
class BcuState:
    """The BCU's memory between cycles (all of it: nothing hidden elsewhere)."""

    initialised: bool = False
    v_ref_mps: float = 0.0
    accel_offset_mps2: float = 0.0  # estimated accelerometer offset (mounting, slope)
    mass_kg: float = 0.0
    omega_prev_rad_s: F4 = field(default_factory=_f4)
    wheel_accel_mps2: F4 = field(default_factory=_f4)
    sensors: tuple[est.SensorHealth, ...] = (est.SensorHealth(),) * N_WHEELS
    valves: tuple[ValveState, ...] = (ValveState(),) * N_WHEELS
    abs_active: B4 = (False, False, False, False)
    abs_exit_s: F4 = field(default_factory=_f4)
    rb_phase: I4 = (0, 0, 0, 0)
    rb_timer_s: F4 = field(default_factory=_f4)
    t_steady_filt_nm: F4 = field(default_factory=_f4)
    dyna_bias_nm: F4 = field(default_factory=_f4)
    motor_request_nm: float = 0.0
    regen_inhibit: bool = False
    fallback: bool = False
    mcu_ok_s: float = 0.0
    links_seen: bool = False  # MCU and VCU were valid at least once (start-up is not a fault)
    pid_integral: float = 0.0
    pid_prev_error: float = 0.0
    gma_s: float = 0.0  # time since a front wheel entered ABS (yaw-moment build-up delay)
    regen_only_entry_wheel_nm: float = 0.0  # per rear wheel regen share frozen at ABS entry
    cycles: int = 0


def initial_state(params: BcuParams) -> BcuState:
    """State before the first cycle (reference speed taken from the first wheel speeds)."""
    return BcuState(mass_kg=params.mass_initial_kg)


# --- helpers -----------------------------------------------------------------------------------
def _lowpass(prev: float, value: float, tau_s: float, dt_s: float) -> float:
    if tau_s <= 0.0:
        return value
    return prev + dt_s / (tau_s + dt_s) * (value - prev)


def _ramp(prev: float, target: float, rate: float, dt_s: float) -> float:
    d = rate * dt_s
    return min(prev + d, max(prev - d, target))


def _shaft_limits(inp: BcuInputs, regen_ok: bool) -> tuple[float, float]:
    """(most negative, most positive) shaft torque the BCU may request this cycle."""
    if not inp.mcu_valid:
        return 0.0, 0.0
    regen = 0.0
    if regen_ok:
        regen = max(0.0, min(inp.regen_allowance_nm, inp.mcu_avail_regen_nm))
    return -regen, max(0.0, inp.mcu_avail_drive_nm)


def _clip(x: float, lo: float, hi: float) -> float:
    return min(hi, max(lo, x))


def rule_based_abs(
    phase: int,
    timer_s: float,
    slip: float,
    wheel_accel_mps2: float,
    accel_x_mps2: float,
    pressure_pa: float,
    supply_pa: float,
    enabled: bool,
    p: BcuParams,
) -> tuple[int, float, int | None]:
    """One cycle of the conventional pneumatic ABS of one wheel.

    Returns (phase, timer, valve command or None = no ABS: follow the normal pressure target).
    The -a threshold is relative to the body: the wheel decelerates by more than
    ``rb_decel_margin_mps2`` beyond the vehicle.
    """
    dt = p.cycle_s
    if not enabled:
        return RB_NORMAL, 0.0, None
    minus_a = wheel_accel_mps2 < accel_x_mps2 - p.rb_decel_margin_mps2
    deep = slip > p.rb_release_slip
    timer_s += dt
    if phase == RB_NORMAL:
        if deep:
            return RB_RELEASE, 0.0, VALVE_EXHAUST
        if minus_a and slip > p.abs_entry_min_slip:
            return RB_HOLD, 0.0, VALVE_HOLD
        return RB_NORMAL, 0.0, None
    if phase == RB_HOLD:
        if deep:
            return RB_RELEASE, 0.0, VALVE_EXHAUST
        if wheel_accel_mps2 >= accel_x_mps2:
            return RB_REAPPLY, 0.0, VALVE_HOLD
        return RB_HOLD, timer_s, VALVE_HOLD
    if phase == RB_RELEASE:
        if wheel_accel_mps2 > 0.0 or slip < p.abs_entry_min_slip:
            return RB_HOLD_ACCEL, 0.0, VALVE_HOLD
        return RB_RELEASE, timer_s, VALVE_EXHAUST
    if phase == RB_HOLD_ACCEL:
        if deep and wheel_accel_mps2 < 0.0:
            return RB_RELEASE, 0.0, VALVE_EXHAUST
        if wheel_accel_mps2 < p.rb_reaccel_mps2 and not deep:
            return RB_REAPPLY, 0.0, VALVE_INFLATE
        return RB_HOLD_ACCEL, timer_s, VALVE_HOLD
    # RB_REAPPLY: stepped pressure rise until the wheel shows -a again
    if deep:
        return RB_RELEASE, 0.0, VALVE_EXHAUST
    if minus_a:
        return RB_HOLD, 0.0, VALVE_HOLD
    if pressure_pa >= supply_pa - PRESSURE_REACHED_PA and timer_s >= p.rb_exit_s:
        return RB_NORMAL, 0.0, None
    period = p.rb_pulse_inflate_s + p.rb_pulse_hold_s
    in_pulse = (timer_s - dt) % period < p.rb_pulse_inflate_s - 1e-9
    return RB_REAPPLY, timer_s, VALVE_INFLATE if in_pulse else VALVE_HOLD


# --- the step ----------------------------------------------------------------------------------
def step(state: BcuState, inputs: BcuInputs, params: BcuParams) -> tuple[BcuState, BcuOutputs]:
    """One BCU cycle. See the module docstring for the strategies and the fail-safe."""
    p, inp = params, inputs
    dt = p.cycle_s
    r = p.wheel_radius_m
    for name in ("wheel_speed_rad_s", "chamber_pressure_pa"):
        if len(getattr(inp, name)) != N_WHEELS:
            raise ValueError(f"BcuInputs.{name}: expected {N_WHEELS} values (fl, fr, rl, rr)")
    omega = tuple(float(w) for w in inp.wheel_speed_rad_s)
    ground = est.wheel_ground_speeds_mps(omega, inp.yaw_rate_rps, p)
    if not state.initialised:
        state = replace(
            state,
            initialised=True,
            v_ref_mps=max(max(ground), 0.0),
            omega_prev_rad_s=omega,
        )
    supply = inp.foot_valve_pressure_pa
    braking = supply > p.braking_pressure_pa

    # --- estimation
    # the accelerometer less its offset as learnt while rolling freely (estimation.py)
    ax = inp.accel_x_mps2 - state.accel_offset_mps2
    prev_ground = est.wheel_ground_speeds_mps(state.omega_prev_rad_s, inp.yaw_rate_rps, p)
    accel = tuple(
        est.filtered_derivative(
            prev_ground[i], ground[i], state.wheel_accel_mps2[i], p.wheel_accel_tau_s, dt
        )
        for i in range(N_WHEELS)
    )
    usable = [not h.excluded for h in state.sensors]
    # brake torque now: pneumatic from the pressure sensors + the motor's share on the rear
    gains = p.brake_gain_nm_per_pa
    pneu_now = [
        est.pneumatic_torque_nm(inp.chamber_pressure_pa[i], gains[i], p) for i in range(N_WHEELS)
    ]
    motor_wheel_now = -inp.mcu_actual_torque_nm * p.driveline_ratio / 2.0 if inp.mcu_valid else 0.0
    tb_now = [pneu_now[i] + (motor_wheel_now if i in REAR else 0.0) for i in range(N_WHEELS)]
    # a wheel accelerating like the body runs at a steady slip (not spinning up, not dropping)
    settled = [abs(accel[i] - ax) < p.vref_free_accel_margin_mps2 for i in range(N_WHEELS)]
    # no brake torque on it either: the wheel rolls at the vehicle's speed
    free = [abs(tb_now[i]) < p.vref_free_wheel_torque_nm and settled[i] for i in range(N_WHEELS)]
    v_ref = est.reference_speed(state.v_ref_mps, ground, usable, free, settled, ax, braking, p)
    offset = est.accel_offset_update(
        state.accel_offset_mps2, state.v_ref_mps, ground, usable, ax, braking, p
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
        )
        for i in range(N_WHEELS)
    )
    excluded = tuple(h.excluded for h in sensors)
    sensor_mask = sum(1 << i for i in range(N_WHEELS) if excluded[i])
    raw_slip = [est.slip(v_ref, ground[i], p) for i in range(N_WHEELS)]
    slip = list(raw_slip)
    acc = list(accel)
    axle_dead = [False] * N_WHEELS
    for i in range(N_WHEELS):
        j = est.AXLE_PARTNER[i]
        if excluded[i] and excluded[j]:
            axle_dead[i] = True
        elif excluded[i]:
            slip[i], acc[i] = raw_slip[j], accel[j]

    # --- faults and fallback
    fault_mcu = (not inp.mcu_valid) or bool(int(inp.mcu_fault_flags) & MCU_REQUEST_FAULT_BITS)
    fault_vcu = not (inp.vcu_demand_valid and inp.regen_allowance_valid)
    faulty = fault_mcu or fault_vcu
    mcu_ok_s = 0.0 if faulty else state.mcu_ok_s + dt
    links_seen = state.links_seen or not faulty
    fallback = state.fallback or faulty
    recovered = mcu_ok_s >= p.mcu_recovery_s or not state.links_seen
    if fallback and not faulty and recovered and not any(state.abs_active):
        fallback = False
    strategy = p.strategy
    if fallback and strategy != "no_abs":
        strategy = "friction_only"
    regen_ok = not fallback and inp.regen_enable and inp.regen_allowance_valid and inp.mcu_valid
    shaft_lo, shaft_hi = _shaft_limits(inp, regen_ok)
    if fallback:
        shaft_lo, shaft_hi = 0.0, 0.0

    mass = state.mass_kg
    if inp.mcu_valid and not any(excluded):
        mass = est.mass_update(mass, tb_now, accel, ax, p)

    decel = max(-ax, 0.0)
    shares = est.axle_load_shares(decel, p)
    inertia = p.wheel_inertia_kg_m2
    k_eff = effective_rate_1_s(p.phase_plane_rate_1_s, dt, p.phase_plane_discrete)
    t_st, t_dy = [0.0] * N_WHEELS, [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        if p.fx_estimator == "torque_balance" and not excluded[i]:
            # the wheel's own force: J domega = F_x r - T_b  =>  F_x = (T_b + J domega) / r
            fx = max(0.0, (tb_now[i] + inertia[i] * accel[i] / r) / r)
        else:
            fx = shares[i] * mass * decel  # measured deceleration x estimated load share
        tp = phase_plane_torque(fx, decel, slip[i], v_ref, p.slip_target, k_eff, r, inertia[i])
        t_st[i], t_dy[i] = tp.steady_nm, tp.dyna_nm
    demand = [est.pneumatic_torque_nm(supply, gains[i], p) for i in range(N_WHEELS)]
    abs_allowed = braking and v_ref > p.abs_min_speed_mps

    # outputs being built
    abs_active = list(state.abs_active)
    abs_exit_s = list(state.abs_exit_s)
    rb_phase = list(state.rb_phase)
    rb_timer = list(state.rb_timer_s)
    tsf = list(state.t_steady_filt_nm)
    bias = list(state.dyna_bias_nm)
    target_nm: list[float | None] = [None] * N_WHEELS  # pneumatic torque target
    direct: list[int | None] = [None] * N_WHEELS  # direct valve command (rule-based phases)
    motor = state.motor_request_nm
    request_mode = REQUEST_NONE
    pid_integral, pid_prev = state.pid_integral, state.pid_prev_error
    gma_s = state.gma_s
    regen_entry = state.regen_only_entry_wheel_nm
    regen_inhibit = state.regen_inhibit and braking

    def blend_regen_wheel_nm() -> float:
        """Per rear wheel regen share of series blending (braking positive)."""
        rear_demand = demand[2] + demand[3]
        if inp.vcu_demand_valid:
            rear_demand = min(rear_demand, mass * inp.demand_decel_mps2 * r)
        axle = min(rear_demand, -shaft_lo * p.driveline_ratio)
        return max(axle, 0.0) / 2.0

    def rule_based_wheel(i: int) -> None:
        """One cycle of the conventional pneumatic ABS on wheel i (friction_only, regen_only)."""
        rb_phase[i], rb_timer[i], direct[i] = rule_based_abs(
            rb_phase[i],
            rb_timer[i],
            slip[i],
            acc[i],
            ax,
            inp.chamber_pressure_pa[i],
            supply,
            abs_allowed and not axle_dead[i],
            p,
        )
        abs_active[i] = rb_phase[i] != RB_NORMAL

    if strategy == "no_abs":
        abs_active = [False] * N_WHEELS
        rb_phase = [RB_NORMAL] * N_WHEELS
        direct = [VALVE_INFLATE] * N_WHEELS
        motor = 0.0

    elif strategy == "friction_only":
        for i in range(N_WHEELS):
            rule_based_wheel(i)
        if any(abs_active):
            regen_inhibit = True
        pre_abs = any(slip[i] > p.regen_pre_abs_slip for i in REAR)
        if regen_inhibit or not braking:
            motor = 0.0
        elif pre_abs:
            motor = _ramp(motor, 0.0, p.regen_ramp_nm_per_s, dt)
        else:
            want = -2.0 * blend_regen_wheel_nm() / p.driveline_ratio
            motor = _ramp(min(motor, 0.0), want, p.regen_ramp_nm_per_s, dt)
        motor = _clip(motor, shaft_lo, 0.0)
        share = -motor * p.driveline_ratio / 2.0
        for i in range(N_WHEELS):
            if direct[i] is None:
                target_nm[i] = demand[i] - (share if i in REAR else 0.0)
        if motor < 0.0:
            request_mode = REQUEST_REGEN_BLEND

    else:  # proposed, proposed_plus, regen_only: phase-plane style entry on the wheels they own
        plus = strategy == "proposed_plus"
        phase_plane_wheels = range(N_WHEELS) if strategy != "regen_only" else REAR
        for i in phase_plane_wheels:
            entry = slip[i] > p.abs_entry_slip or (
                acc[i] < ax - p.abs_entry_decel_margin_mps2 and slip[i] > p.abs_entry_min_slip
            )
            if not abs_allowed or axle_dead[i]:
                abs_active[i], abs_exit_s[i] = False, 0.0
            elif not abs_active[i] and entry:
                abs_active[i], abs_exit_s[i] = True, 0.0
                tsf[i] = min(t_st[i], demand[i])
                bias[i] = 0.0
            elif abs_active[i]:
                below = demand[i] < tsf[i] + bias[i]
                abs_exit_s[i] = abs_exit_s[i] + dt if below else 0.0
                if abs_exit_s[i] >= p.abs_exit_s:
                    abs_active[i], abs_exit_s[i] = False, 0.0
            if abs_active[i]:
                tsf[i] = _lowpass(tsf[i], t_st[i], p.steady_torque_tau_s, dt)
                if plus and p.bias_adapt_tau_s > 0.0:
                    bias[i] = _lowpass(bias[i], bias[i] + t_dy[i], p.bias_adapt_tau_s, dt)
            else:
                tsf[i], bias[i] = t_st[i], 0.0
        if strategy == "regen_only":
            for i in (0, 1):
                rule_based_wheel(i)
                if direct[i] is None:
                    target_nm[i] = demand[i]
        else:
            for i in (0, 1):
                target_nm[i] = tsf[i] + bias[i] + t_dy[i] if abs_active[i] else demand[i]
            # yaw-moment build-up delay (GMA) on the steered axle: once a front wheel is in
            # ABS, the other front wheel's torque may exceed it by a difference that grows at
            # gma_rate_nm_per_s, so a split-mu yaw moment builds slowly enough for the driver
            if p.gma_rate_nm_per_s > 0.0 and (abs_active[0] or abs_active[1]):
                gma_s += dt
                low = min(target_nm[0], target_nm[1])
                for i in (0, 1):
                    target_nm[i] = min(target_nm[i], low + p.gma_rate_nm_per_s * gma_s)
            else:
                gma_s = 0.0

        rear_abs = [i for i in REAR if abs_active[i]]
        if strategy == "regen_only":
            if rear_abs:
                if not any(state.abs_active[i] for i in REAR):
                    regen_entry = -min(state.motor_request_nm, 0.0) * p.driveline_ratio / 2.0
                    pid_integral, pid_prev = 0.0, 0.0
                err = max(slip[i] for i in REAR) - p.slip_target
                base = -2.0 * regen_entry / p.driveline_ratio
                u_pi = p.pid_kp_nm * err + p.pid_ki_nm_per_s * pid_integral
                u = u_pi + p.pid_kd_nm_s * (err - pid_prev) / dt
                raw = base + u
                motor = _clip(raw, shaft_lo, shaft_hi)
                # conditional integration: no integration that pushes further into saturation
                if not ((raw > shaft_hi and err > 0) or (raw < shaft_lo and err < 0)):
                    pid_integral += err * dt
                pid_prev = err
                request_mode = REQUEST_ABS
                for i in REAR:
                    if slip[i] > p.rb_lock_slip:
                        rb_phase[i] = RB_RELEASE
                    elif rb_phase[i] == RB_RELEASE and slip[i] < p.rb_lock_slip / 2.0:
                        rb_phase[i] = RB_NORMAL
                    if rb_phase[i] == RB_RELEASE:
                        direct[i] = VALVE_EXHAUST
                    else:
                        target_nm[i] = demand[i] - regen_entry
            else:
                regen_entry, pid_integral, pid_prev = 0.0, 0.0, 0.0
                want = -2.0 * blend_regen_wheel_nm() / p.driveline_ratio if braking else 0.0
                motor = _clip(
                    _ramp(min(motor, 0.0), want, p.regen_ramp_nm_per_s, dt), shaft_lo, 0.0
                )
                for i in REAR:
                    rb_phase[i] = RB_NORMAL
                    target_nm[i] = demand[i] + motor * p.driveline_ratio / 2.0
                if motor < 0.0:
                    request_mode = REQUEST_REGEN_BLEND
        else:
            if rear_abs:
                common = sum(t_dy[i] for i in rear_abs) / len(rear_abs)
                if plus:
                    common += p.regen_bias_nm * p.driveline_ratio / 2.0
                motor = _clip(-2.0 * common / p.driveline_ratio, shaft_lo, shaft_hi)
                request_mode = REQUEST_ABS
            else:
                want = -2.0 * blend_regen_wheel_nm() / p.driveline_ratio if braking else 0.0
                motor = _clip(
                    _ramp(min(motor, 0.0), want, p.regen_ramp_nm_per_s, dt), shaft_lo, 0.0
                )
                if motor < 0.0:
                    request_mode = REQUEST_REGEN_BLEND
            delivered = -motor * p.driveline_ratio / 2.0
            for i in REAR:
                wanted = tsf[i] + bias[i] + t_dy[i] if abs_active[i] else demand[i]
                target_nm[i] = wanted - delivered

    # --- valves
    valves = list(state.valves)
    p_target = [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        if axle_dead[i] or direct[i] is not None:
            cmd = VALVE_INFLATE if axle_dead[i] else direct[i]
            valves[i] = command(valves[i], cmd, p)
            p_target[i] = (
                supply
                if cmd == VALVE_INFLATE
                else (inp.chamber_pressure_pa[i] if cmd == VALVE_HOLD else 0.0)
            )
        else:
            tgt = target_nm[i] if target_nm[i] is not None else demand[i]
            p_target[i] = min(est.pressure_for_torque_pa(tgt, gains[i], p), supply)
            if p_target[i] >= supply - PRESSURE_REACHED_PA:
                # the target is the driver's pressure: pass-through (de-energised valve)
                valves[i] = command(valves[i], VALVE_INFLATE, p)
            else:
                valves[i] = valve_for_target(
                    valves[i], p_target[i], inp.chamber_pressure_pa[i], supply, p
                )
    # select-low with one sensor left: the excluded wheel, whose state nobody can see, follows
    # its axle partner's pressure scaled by sensor_fault_pressure_ratio, so that it sits below
    # the torque that holds the partner at lambda* and a wheel already locked unlocks
    for i in range(N_WHEELS):
        j = est.AXLE_PARTNER[i]
        if excluded[i] and not excluded[j]:
            partner_pa = min(p_target[j], inp.chamber_pressure_pa[j])
            tgt = est.pressure_for_torque_pa(
                p.sensor_fault_pressure_ratio * est.pneumatic_torque_nm(partner_pa, gains[j], p),
                gains[i],
                p,
            )
            p_target[i] = min(tgt, supply)
            valves[i] = valve_for_target(
                state.valves[i], p_target[i], inp.chamber_pressure_pa[i], supply, p
            )
            abs_active[i] = abs_active[j]

    if not braking and strategy != "regen_only":
        regen_inhibit = False
    motor = _clip(motor, shaft_lo, shaft_hi)
    if not math.isfinite(motor):
        raise ValueError("BCU: motor torque request is not finite (check the inputs)")

    new_state = BcuState(
        initialised=True,
        v_ref_mps=v_ref,
        accel_offset_mps2=offset,
        mass_kg=mass,
        omega_prev_rad_s=omega,
        wheel_accel_mps2=accel,
        sensors=sensors,
        valves=tuple(valves),
        abs_active=tuple(abs_active),
        abs_exit_s=tuple(abs_exit_s),
        rb_phase=tuple(rb_phase),
        rb_timer_s=tuple(rb_timer),
        t_steady_filt_nm=tuple(tsf),
        dyna_bias_nm=tuple(bias),
        motor_request_nm=motor,
        regen_inhibit=regen_inhibit,
        fallback=fallback,
        mcu_ok_s=mcu_ok_s,
        links_seen=links_seen,
        pid_integral=pid_integral,
        pid_prev_error=pid_prev,
        gma_s=gma_s,
        regen_only_entry_wheel_nm=regen_entry,
        cycles=state.cycles + 1,
    )
    outputs = BcuOutputs(
        valve_cmd=tuple(v.cmd for v in valves),
        motor_torque_request_nm=motor,
        request_mode=request_mode if motor != 0.0 else REQUEST_NONE,
        abs_active=tuple(abs_active),
        fallback_active=fallback,
        fault_mcu=fault_mcu,
        fault_vcu=fault_vcu,
        fault_sensor_mask=sensor_mask,
        strategy=strategy,
        v_ref_mps=v_ref,
        mass_estimate_kg=mass,
        slip=tuple(slip),
        wheel_accel_mps2=tuple(acc),
        t_steady_nm=tuple(tsf),
        t_dyna_nm=tuple(t_dy),
        pressure_target_pa=tuple(p_target),
    )
    return new_state, outputs


# --- CAN ---------------------------------------------------------------------------------------
TORQUE_REQUEST_LIMIT_NM = 4000.0  # DBC range of BCU_MotorTorqueRequest.TorqueRequest
REF_SPEED_LIMIT_KMH = 150.0  # DBC range of BCU_Status.VehicleRefSpeed


def frame_signals(outputs: BcuOutputs, params: BcuParams) -> dict[str, dict[str, float]]:
    """Signal dicts of BCU_MotorTorqueRequest and BCU_Status (physical values, within the DBC)."""
    code = STRATEGY_CODE[params.strategy]
    torque = _clip(
        outputs.motor_torque_request_nm, -TORQUE_REQUEST_LIMIT_NM, TORQUE_REQUEST_LIMIT_NM
    )
    fl, fr, rl, rr = (1.0 if a else 0.0 for a in outputs.abs_active)
    return {
        "BCU_MotorTorqueRequest": {
            "AbsActive": 1.0 if any(outputs.abs_active) else 0.0,
            "RequestMode": float(outputs.request_mode),
            "TorqueRequest": torque,
            "Strategy": float(code),
        },
        "BCU_Status": {
            "AbsActiveFL": fl,
            "AbsActiveFR": fr,
            "AbsActiveRL": rl,
            "AbsActiveRR": rr,
            "FallbackActive": 1.0 if outputs.fallback_active else 0.0,
            "FaultMcu": 1.0 if outputs.fault_mcu else 0.0,
            "FaultVcu": 1.0 if outputs.fault_vcu else 0.0,
            "FaultSensorMask": float(outputs.fault_sensor_mask),
            "Strategy": float(code),
            "VehicleRefSpeed": _clip(outputs.v_ref_mps * 3.6, 0.0, REF_SPEED_LIMIT_KMH),
        },
    }
