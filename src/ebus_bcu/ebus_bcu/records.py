"""The records of the BCU step: what passes between its stages and strategies in a cycle, what
each part remembers between cycles, and the wheel tuples.

A leaf module (it imports nothing of ebus_bcu): the stages, the strategies, the laws, the step
(bcu.py) and its callers import their types from here, so that no module imports back up the
stage order and nobody imports bcu.py for a type. Conventions as in bcu.py: wheel order fl, fr,
rl, rr; torque braking positive; slip positive in braking; pressures gauge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ebus_msgs_py.constants import VALVE_INFLATE

N_WHEELS = 4
FRONT = (0, 1)
REAR = (2, 3)

F4 = tuple[float, float, float, float]
B4 = tuple[bool, bool, bool, bool]
I4 = tuple[int, int, int, int]

REQUEST_NONE, REQUEST_REGEN_BLEND, REQUEST_ABS = 0, 1, 2  # BCU_MotorTorqueRequest.RequestMode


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
    yaw_rate_rad_s: float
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
class Estimate:
    """This cycle's estimate, what the strategies act on.

    ``slip`` and ``wheel_accel_mps2`` are the control view: a wheel whose sensor is excluded
    carries its axle partner's values; ``axle_dead`` marks both sensors of an axle excluded.
    """

    v_ref_mps: float
    accel_x_mps2: float  # body acceleration less the learnt offset, negative when braking
    mass_kg: float
    excluded: B4  # wheel-speed sensor judged implausible (latched)
    axle_dead: B4
    slip: F4
    wheel_accel_mps2: F4  # ground-speed derivative of the wheel, m/s^2
    t_steady_nm: F4  # phase-plane T_steady per wheel (unfiltered)
    t_dyna_nm: F4  # phase-plane T_dyna per wheel
    demand_nm: F4  # driver's brake torque per wheel: the foot-valve pressure's
    pneumatic_nm: F4  # pneumatic brake torque per wheel now, from the chamber pressure sensors
    foot_valve_pressure_pa: float
    braking: bool  # foot-valve pressure above braking_pressure_pa
    abs_allowed: bool  # braking and v_ref above abs_min_speed_mps
    excluded_s: F4 = (0.0, 0.0, 0.0, 0.0)  # time since each sensor's exclusion (0: not excluded)

    @property
    def sensor_fault_mask(self) -> int:
        """Bit i = wheel i (fl, fr, rl, rr) excluded."""
        return sum(1 << i for i in range(N_WHEELS) if self.excluded[i])


@dataclass(frozen=True)
class Supervision:
    """This cycle's verdict: faults, fallback, the strategy in effect and the shaft limits."""

    fault_mcu: bool
    fault_vcu: bool
    fallback: bool
    strategy: str  # the strategy in effect this cycle (friction_only in fallback)
    shaft_min_nm: float  # most negative shaft torque (most regen) the BCU may request, <= 0
    shaft_max_nm: float  # most positive (drive) shaft torque, >= 0


@dataclass(frozen=True)
class Command:
    """One strategy's output for one cycle.

    Per wheel, ``valve_override`` (a direct valve command: rule-based phases, pass-through)
    wins; otherwise the chamber tracks ``torque_target_nm`` (pneumatic torque at the wheel,
    braking positive; None = the driver's demand). ``motor_request_nm`` is the shaft torque
    (+ drives, - regen) before the actuation stage's final clip to the supervision's limits.
    """

    torque_target_nm: tuple[float | None, ...]
    valve_override: tuple[int | None, ...]
    motor_request_nm: float
    request_mode: int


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
    # the ABS warning signal (stages/warning.py); lit unless the warning stage says otherwise
    abs_warning_lamp: bool = True
    fault_modulator_mask: int = 0  # bit i = wheel i: chamber pressure does not follow its valve


# --- the memory between cycles: one part per stage, all of it in BcuState ---------------------
@dataclass(frozen=True)
class ControlMemory:
    """What the strategies remember between cycles (torques N m at the wheel, braking positive).

    ``abs_active`` is the flag as published (after actuation: a wheel without its sensor takes
    its axle partner's); ``motor_request_nm`` the shaft request sent last cycle.
    """

    abs_active: B4 = (False, False, False, False)
    abs_exit_s: F4 = (0.0, 0.0, 0.0, 0.0)  # phase-plane strategies: time below the exit bound
    rb_phase: I4 = (0, 0, 0, 0)  # rule-based ABS phase (laws.rule_based.RB_*)
    rb_timer_s: F4 = (0.0, 0.0, 0.0, 0.0)
    t_steady_filt_nm: F4 = (0.0, 0.0, 0.0, 0.0)  # low-passed T_steady (the pneumatic target)
    dyna_bias_nm: F4 = (0.0, 0.0, 0.0, 0.0)  # proposed_plus: T_dyna learnt into the target
    motor_request_nm: float = 0.0  # shaft, + drives, - regen
    regen_inhibit: bool = False  # friction_only: no regen until the pedal is released
    pid_integral: float = 0.0  # regen_only slip PID (slip s)
    pid_prev_error: float = 0.0
    gma_s: float = 0.0  # time since a front wheel entered ABS (yaw-moment build-up delay)
    regen_only_entry_wheel_nm: float = 0.0  # per rear wheel regen share frozen at ABS entry
    # the actuation stage's: each wheel's axle partner's pneumatic torque, low-passed (what a
    # wheel without its sensor follows)
    partner_torque_nm: F4 = (0.0, 0.0, 0.0, 0.0)
    unseen_error_pa_s: F4 = (0.0, 0.0, 0.0, 0.0)  # a wheel without its sensor: pressure error


@dataclass(frozen=True)
class SensorHealth:
    """Plausibility bookkeeping of one wheel-speed sensor."""

    excluded: bool = False
    excluded_s: float = 0.0  # time since the exclusion (0 while not excluded)
    overspeed_cycles: int = 0
    frozen_cycles: int = 0
    frozen_ref_mps: float = 0.0
    zero_s: float = 0.0
    since_deep_s: float = math.inf  # time since the reading was last deeper than the spin-up slip


def _f4(v: float = 0.0) -> F4:
    return (v, v, v, v)


@dataclass(frozen=True)
class EstimatorState:
    """The estimator's memory between cycles."""

    initialised: bool = False
    v_ref_mps: float = 0.0
    accel_offset_mps2: float = 0.0  # estimated accelerometer offset (mounting, slope)
    mass_kg: float = 0.0
    omega_prev_rad_s: F4 = field(default_factory=_f4)
    wheel_accel_mps2: F4 = field(default_factory=_f4)  # each wheel's own (filtered) sensor
    sensors: tuple[SensorHealth, ...] = (SensorHealth(),) * N_WHEELS
    t_s: float = 0.0  # time stamp of the sample this state was last updated with


@dataclass(frozen=True)
class SupervisorState:
    """The supervisor's memory between cycles."""

    fallback: bool = False
    mcu_ok_s: float = 0.0  # time the links have been valid without a break
    links_seen: bool = False  # MCU and VCU were valid at least once (start-up is not a fault)
    entries: int = 0  # times the fallback began after start-up


@dataclass(frozen=True)
class ValveState:
    """Last valve command of one wheel, how long it has been kept (s), and the commands sent in
    the last cycles, newest first (``sent[0]`` is ``cmd``; as many as still act within
    ``valve_latency_s``, at least one)."""

    cmd: int = VALVE_INFLATE
    held_s: float = 0.0
    sent: tuple[int, ...] = (VALVE_INFLATE,)


@dataclass(frozen=True)
class WarningState:
    """The warning stage's memory between cycles."""

    sensors_ok_s: float = 0.0  # time every wheel-speed sensor has given a plausible signal
    cycle_step: int = 0  # next step of VALVE_CYCLE; len(VALVE_CYCLE) once the cycle is complete
    cycle_step_s: float = 0.0  # time the present step has been commanded
    checked: bool = False  # the self-check has passed
    latched: bool = False  # a fault was seen since power-up
    mismatch_s: F4 = (0.0, 0.0, 0.0, 0.0)  # time each chamber has not followed its command
    modulator_fault: B4 = (False, False, False, False)
    pressure_prev_pa: F4 | None = None  # last cycle's chamber pressure samples
    supply_prev_pa: float = 0.0  # last cycle's foot-valve pressure sample
    sent: tuple[tuple[int, ...], ...] = ((),) * N_WHEELS  # commands sent per wheel, newest first


@dataclass(frozen=True)
class BcuState:
    """The BCU's memory between cycles (all of it: nothing hidden elsewhere), one part per
    stage."""

    estimator: EstimatorState = field(default_factory=EstimatorState)
    supervisor: SupervisorState = field(default_factory=SupervisorState)
    control: ControlMemory = field(default_factory=ControlMemory)
    valves: tuple[ValveState, ...] = (ValveState(),) * N_WHEELS
    warning: WarningState = field(default_factory=WarningState)
    cycles: int = 0
