"""BCU parameters: one frozen object, loaded from a ROS 2 ``--params-file`` YAML or a mapping.

Every field carries its unit in the name (``unit="1"``: dimensionless) and, in its metadata, a
one-line description and an allowed range (`ebus_msgs_py.params.param`); the one loader checks
them and the BCU node declares its ROS parameters from the same metadata, so the file, the pure
code and the node agree. Nothing has a default here: the values live in
``ebus_abs_ws/params/bcu.yaml`` (with their source or the word "assumed").

Sign conventions (used throughout ebus_bcu): wheel brake torque positive = braking; motor shaft
torque positive = driving, negative = regenerative braking; slip positive in braking; pressures
gauge (0 = atmosphere).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ebus_bcu.strategy_names import STRATEGIES
from ebus_msgs_py import params as _params
from ebus_msgs_py.e2e import E2EReceiveParams
from ebus_msgs_py.params import ParameterError
from ebus_msgs_py.params import param as _p

NODE_NAME = "bcu"
FX_ESTIMATORS = ("torque_balance", "load")


@dataclass(frozen=True)
class BcuParams(E2EReceiveParams):
    """Calibration of the brake control unit (SI units; see the module docstring for signs)."""

    NODE = NODE_NAME

    strategy: str = _p("ABS / allocation strategy", choices=STRATEGIES)
    cycle_s: float = _p("control cycle", 0.001, 0.05)
    # --- vehicle calibration (what the BCU believes about the bus)
    wheel_radius_m: float = _p("dynamic rolling radius", 0.2, 1.0)
    wheel_inertia_front_kg_m2: float = _p("front wheel + brake drum inertia", 0.1, 100.0)
    wheel_inertia_rear_kg_m2: float = _p(
        "rear (twin) wheel + drum + half shaft inertia", 0.1, 100.0
    )
    powertrain_inertia_motor_kg_m2: float = _p(
        "motor rotor + gearbox inertia at the motor shaft", 0.0, 10.0
    )
    driveline_ratio: float = _p("motor shaft to axle ratio i_g * i_0", 1.0, 30.0, unit="1")
    mass_initial_kg: float = _p("vehicle mass estimate before any braking", 1000.0, 40000.0)
    mass_min_kg: float = _p("lower bound of the mass estimate (unladen)", 1000.0, 40000.0)
    mass_max_kg: float = _p("upper bound of the mass estimate (laden)", 1000.0, 40000.0)
    mass_estimation_tau_s: float = _p(
        "time constant of the online mass estimate (0 = off)", 0.0, 100.0
    )
    mass_estimation_min_decel_mps2: float = _p("decel above which the mass is estimated", 0.1, 10.0)
    resistance_force_n: float = _p(
        "rolling + air resistance assumed in the mass estimate", 0.0, 20000.0
    )
    front_axle_load_share: float = _p("static front axle share of the weight", 0.1, 0.9, unit="1")
    cg_height_m: float = _p("centre of gravity height", 0.2, 3.0)
    wheelbase_m: float = _p("wheelbase", 1.0, 10.0)
    track_front_m: float = _p("front track (yaw-rate correction of wheel speeds)", 0.5, 3.5)
    track_rear_m: float = _p("rear track (yaw-rate correction of wheel speeds)", 0.5, 3.5)
    brake_gain_front_nm_per_pa: float = _p(
        "front brake torque per chamber pressure above threshold", 0.0, 1.0
    )
    brake_gain_rear_nm_per_pa: float = _p(
        "rear brake torque per chamber pressure above threshold", 0.0, 1.0
    )
    brake_threshold_pa: float = _p("chamber pressure at which the shoes touch", 0.0, 3e5)
    gravity_mps2: float = _p("gravitational acceleration", 9.0, 10.0)
    # --- estimation
    slip_speed_eps_mps: float = _p("v_eps in lambda = (v - omega r) / max(v, v_eps)", 0.01, 10.0)
    vref_up_gain_1_s: float = _p(
        "reference speed correction gain towards a faster wheel", 0.0, 1000.0
    )
    vref_down_gain_1_s: float = _p(
        "reference speed correction gain towards a slower fastest wheel", 0.0, 100.0
    )
    vref_max_braked_slip: float = _p(
        "while braking, only a fastest wheel slipping more than this pulls v_ref down",
        0.0,
        0.9,
        unit="1",
    )
    vref_correction_limit_mps2: float = _p(
        "max rate the wheels may move v_ref beyond the accelerometer", 0.0, 100.0
    )
    vref_free_wheel_torque_nm: float = _p(
        "a wheel with less brake torque than this rolls freely: a speed reference", 0.0, 1e4
    )
    vref_free_accel_margin_mps2: float = _p(
        "a wheel is a speed reference only while it accelerates like the body within this",
        0.0,
        100.0,
    )
    vref_offset_gain_1_s2: float = _p(
        "accelerometer offset observer gain, learnt while rolling freely", 0.0, 1.0e4
    )
    vref_offset_limit_mps2: float = _p(
        "largest accelerometer offset (mounting, slope) the BCU will learn", 0.0, 5.0
    )
    vref_free_gain_1_s: float = _p(
        "reference speed gain to the fastest wheel when not braking", 0.0, 1000.0
    )
    wheel_accel_tau_s: float = _p("time constant of the wheel acceleration filter", 0.0, 1.0)
    braking_pressure_pa: float = _p("foot-valve pressure above which the driver brakes", 0.0, 5e5)
    # --- wheel-speed sensor plausibility
    sensor_overspeed_margin_mps: float = _p(
        "a wheel faster than v_ref by this (plus 10 %) is implausible", 0.1, 50.0
    )
    sensor_overspeed_cycles: int = _p("cycles of overspeed before a sensor is excluded", 1, 1000)
    sensor_stuck_cycles: int = _p(
        "cycles of an unchanged non-zero reading before 'stuck'", 2, 10000
    )
    sensor_stuck_ref_change_mps: float = _p(
        "v_ref change during a frozen reading that proves it stuck", 0.01, 50.0
    )
    sensor_zero_speed_mps: float = _p("wheel ground speed counted as standing", 0.0, 5.0)
    sensor_zero_max_s: float = _p(
        "time a wheel may stand with its brake released while v_ref is high", 0.01, 10.0
    )
    sensor_zero_release_pa: float = _p("chamber pressure counted as released", 0.0, 3e5)
    sensor_fault_release_ratio: float = _p(
        "brake torque of a wheel without its sensor, relative to its axle partner, "
        "for sensor_fault_release_s after the exclusion",
        0.0,
        1.0,
        unit="1",
    )
    sensor_fault_release_s: float = _p(
        "time after a sensor's exclusion its wheel brakes at sensor_fault_release_ratio",
        0.0,
        10.0,
    )
    sensor_fault_partner_tau_s: float = _p(
        "low-pass time constant of the axle partner's torque a wheel without its sensor follows",
        0.0,
        5.0,
    )
    sensor_fault_yaw_gain_nm_s: float = _p(
        "brake torque added to a wheel without its sensor per rad/s of yaw rate towards its "
        "partner's side (after sensor_fault_release_s)",
        0.0,
        1e7,
    )
    sensor_fault_max_ratio: float = _p(
        "most brake torque of a wheel without its sensor, relative to its axle partner",
        0.0,
        1.0,
        unit="1",
    )
    sensor_fault_dither_s: float = _p(
        "a wheel without its sensor: a valve pulse once its integrated pressure error reaches "
        "pressure_deadband_pa times this",
        0.0,
        10.0,
    )
    sensor_fault_pressure_ratio: float = _p(
        "brake torque of a wheel without its sensor, relative to its axle partner, "
        "after sensor_fault_release_s",
        0.0,
        1.0,
        unit="1",
    )
    sensor_check_min_speed_mps: float = _p("v_ref above which sensors are checked", 0.0, 50.0)
    sensor_spin_up_slip: float = _p(
        "a reading deeper than this slip marks a wheel that may then outrun the bus while it "
        "spins up (its overspeed does not count for tyre_relaxation_length_m / "
        "sensor_check_min_speed_mps)",
        0.0,
        1.0,
        unit="1",
    )
    tyre_relaxation_length_m: float = _p(
        "the tyre's relaxation length the BCU believes (the spin-up allowance above)", 0.0, 5.0
    )
    # --- phase-plane law
    slip_target: float = _p("lambda*, the target slip", 0.01, 0.5, unit="1")
    phase_plane_rate_1_s: float = _p(
        "k, first-order convergence rate of the slip error", 0.1, 500.0
    )
    phase_plane_discrete: bool = _p("use the exact discrete-time rate (1 - exp(-k dt)) / dt")
    fx_estimator: str = _p(
        "F_x per wheel: torque_balance (T_b + J domega, own wheel) or load (m a x load share)",
        choices=FX_ESTIMATORS,
    )
    steady_torque_tau_s: float = _p("low-pass of T_steady before the pneumatic target", 0.0, 1.0)
    # --- ABS entry / exit (phase-plane strategies)
    abs_entry_slip: float = _p("slip that starts ABS on a wheel", 0.01, 0.9, unit="1")
    abs_entry_decel_margin_mps2: float = _p(
        "wheel decel beyond the body decel that starts ABS", 0.1, 100.0
    )
    abs_entry_min_slip: float = _p("slip needed with the decel criterion", 0.0, 0.9, unit="1")
    abs_entry_min_deficit_mps: float = _p(
        "speed deficit (reference less wheel) needed with the decel criterion", 0.0, 5.0
    )
    abs_exit_s: float = _p(
        "time the driver demand must stay below the ABS torque to leave ABS", 0.0, 10.0
    )
    abs_min_speed_mps: float = _p(
        "below this reference speed ABS is off (wheels may lock)", 0.0, 10.0
    )
    # --- rule-based pneumatic ABS (friction_only; front of regen_only; lock guard)
    rb_release_slip: float = _p("slip that starts a pressure release", 0.01, 0.9, unit="1")
    rb_decel_margin_mps2: float = _p(
        "wheel decel beyond the body decel that holds pressure (-a)", 0.1, 100.0
    )
    rb_reaccel_mps2: float = _p(
        "wheel acceleration that ends the post-release hold (+a)", 0.0, 100.0
    )
    rb_pulse_inflate_s: float = _p("inflate pulse length of the stepped reapply", 0.001, 1.0)
    rb_pulse_hold_s: float = _p("hold length between reapply pulses", 0.0, 1.0)
    rb_exit_s: float = _p(
        "stepped reapply at full supply pressure for this long ends ABS", 0.0, 10.0
    )
    rb_lock_slip: float = _p(
        "lock guard slip (regen_only rear): release the friction brake above it",
        0.05,
        1.0,
        unit="1",
    )
    # --- pressure control (valve)
    valve_switch_s: float = _p(
        "solenoid switching time (lost flow time after a state change)", 0.0, 0.05
    )
    valve_min_pulse_s: float = _p("shortest time a valve state is kept", 0.0, 0.1)
    valve_inflate_rate_1_s: float = _p(
        "choked filling rate per absolute supply pressure: dP/dt = rate * P_supply_abs", 0.01, 100.0
    )
    valve_exhaust_tau_s: float = _p(
        "choked exhaust time constant of the absolute chamber pressure", 0.001, 5.0
    )
    atmospheric_pressure_pa: float = _p("ambient pressure (absolute)", 5e4, 1.2e5)
    valve_latency_s: float = _p(
        "time from the pressure sample to the valve acting on the new command", 0.0, 0.05
    )
    valve_solenoid_delay_s: float = _p(
        "modulator solenoid pull-in / drop-out delay (part of valve_latency_s)", 0.0, 0.05
    )
    pressure_deadband_pa: float = _p("pressure error below which the valve holds", 0.0, 2e5)
    valve_inflate_error_ratio: float = _p(
        "an inflate pulse fires once the pressure error is this share of the step one minimum "
        "pulse makes (0.5: the state nearest the target; 1: never past it)",
        0.0,
        10.0,
        unit="1",
    )
    valve_exhaust_error_ratio: float = _p(
        "an exhaust pulse fires once the pressure error is this share of the step one minimum "
        "pulse makes (0.5: the state nearest the target; 1: never past it)",
        0.0,
        10.0,
        unit="1",
    )
    valve_hold_max_error_share: float = _p(
        "under anti-lock control, the hold band's pressure error is at most this share of the "
        "target (the brake torque's relative error), not below the nearest state's",
        0.0,
        10.0,
        unit="1",
    )
    valve_hold_relax_s: float = _p(
        "under anti-lock control, a hold relaxes the pulse ratios to the nearest state (0.5) "
        "over this time (0: never)",
        0.0,
        5.0,
    )
    # --- regenerative braking
    regen_ramp_nm_per_s: float = _p("max change of the regen request (shaft)", 1.0, 1e6)
    regen_pre_abs_slip: float = _p(
        "rear slip at which friction_only starts ramping regen out", 0.0, 0.9, unit="1"
    )
    # --- regen_only: motor PID on slip (shaft N m per unit slip; positive output drives)
    pid_kp_nm: float = _p("proportional gain", 0.0, 1e6)
    pid_ki_nm_per_s: float = _p("integral gain", 0.0, 1e7)
    pid_kd_nm_s: float = _p("derivative gain", 0.0, 1e5)
    # --- proposed_plus
    bias_adapt_tau_s: float = _p(
        "time constant of the adaptive de-bias of T_steady (0 = off)", 0.0, 10.0
    )
    # --- left/right regulation of the axles (every ABS strategy; laws/axle.py)
    gma_rate_nm_per_s: float = _p(
        "rate at which the front left/right brake torque difference may grow once a front "
        "wheel is in ABS (yaw-moment build-up; 0 = off)",
        0.0,
        1e6,
    )
    gma_initial_nm: float = _p(
        "front left/right brake torque difference allowed at a front wheel's first ABS cycle",
        0.0,
        1e5,
    )
    gma_max_nm: float = _p(
        "largest front left/right brake torque difference the yaw-moment build-up allows",
        0.0,
        1e6,
    )
    rear_split_max_nm: float = _p(
        "largest rear left/right brake torque difference while a rear wheel is in ABS "
        "(modified individual regulation; 0 = select-low)",
        0.0,
        1e5,
    )
    axle_brake_tolerance_ratio: float = _p(
        "under the rule-based cap the higher wheel of an axle may brake this part above the "
        "lower one's measured torque before the allowance counts (the two brakes' gain spread)",
        0.0,
        1.0,
        unit="1",
    )
    # --- fail-safe
    mcu_recovery_s: float = _p(
        "time both CAN links must be valid again to leave the fallback (in ABS too)", 0.0, 100.0
    )
    # --- ABS warning signal (UN R13 Annex 13 para 4.1; stages/warning.py)
    warning_sensor_signal_mps: float = _p(
        "wheel ground speed above which a wheel-speed sensor gives a signal the self-check "
        "can judge",
        0.0,
        10.0,
    )
    warning_sensor_check_s: float = _p(
        "time every wheel-speed sensor must give a plausible signal to pass the self-check",
        0.0,
        10.0,
    )
    warning_pulse_s: float = _p(
        "length of each hold and exhaust pulse of the power-up modulator cycle "
        "(at least the minimum valve pulse)",
        0.0,
        1.0,
    )
    warning_modulator_fault_s: float = _p(
        "time a chamber pressure must fail to follow its valve command to count as a "
        "modulator fault",
        0.01,
        10.0,
    )
    warning_follow_min_change_pa: float = _p(
        "predicted one-cycle pressure change below which inflate/exhaust are not judged",
        0.0,
        5e5,
    )
    warning_follow_ratio: float = _p(
        "share of the predicted one-cycle change an inflating/exhausting chamber must show",
        0.0,
        1.0,
        unit="1",
    )
    warning_hold_tolerance_pa: float = _p(
        "one-cycle pressure change of a held chamber beyond which it is not held", 0.0, 5e5
    )

    def __post_init__(self) -> None:
        _params.check(self)
        if not self.mass_min_kg <= self.mass_initial_kg <= self.mass_max_kg:
            raise ParameterError(
                f"bcu.mass_initial_kg = {self.mass_initial_kg!r}: must lie within "
                f"[bcu.mass_min_kg, bcu.mass_max_kg] = [{self.mass_min_kg:g}, "
                f"{self.mass_max_kg:g}] kg"
            )

    # --- derived calibration, per wheel in the order fl, fr, rl, rr
    @property
    def lambda_star(self) -> float:
        """The target slip lambda* (alias of ``slip_target``, the name metrics use)."""
        return self.slip_target

    @property
    def rear_common_inertia_kg_m2(self) -> float:
        """Inertia one rear wheel sees when both rear wheels turn together (open differential:
        the motor's reflected inertia J_m i^2 is shared by the two wheels in common mode)."""
        return (
            self.wheel_inertia_rear_kg_m2
            + self.powertrain_inertia_motor_kg_m2 * self.driveline_ratio**2 / 2.0
        )

    @property
    def wheel_inertia_kg_m2(self) -> tuple[float, float, float, float]:
        jf, jr = self.wheel_inertia_front_kg_m2, self.rear_common_inertia_kg_m2
        return (jf, jf, jr, jr)

    @property
    def brake_gain_nm_per_pa(self) -> tuple[float, float, float, float]:
        kf, kr = self.brake_gain_front_nm_per_pa, self.brake_gain_rear_nm_per_pa
        return (kf, kf, kr, kr)

    @property
    def strategy_code(self) -> int:
        """``strategy``'s DBC code (its place in strategy_names.STRATEGIES; what the compiled
        step reads)."""
        return STRATEGIES.index(self.strategy)

    @property
    def fx_torque_balance(self) -> bool:
        """``fx_estimator`` is ``torque_balance`` (a flag the compiled estimate stage reads)."""
        return self.fx_estimator == "torque_balance"


def default_params_path() -> Path:
    """``ebus_abs_ws/params/bcu.yaml`` of the source tree this package lives in (an installed
    package has none: check ``is_file()``)."""
    return _params.source_tree_file(__file__, "bcu.yaml")


def load_bcu_params(
    source: str | Path | Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> BcuParams:
    """Load and check the BCU parameters (`ebus_msgs_py.params.load`).

    ``source``: a path to a ROS 2 params file (``bcu: ros__parameters: {...}``), the same
    structure as a mapping, or a flat mapping of the fields; None reads `default_params_path()`.
    ``overrides`` replace single values (e.g. ``{"strategy": "friction_only"}``). Unknown and
    missing names, wrong types and out-of-range values raise `ParameterError` naming them.
    """
    return _params.load(BcuParams, default_params_path() if source is None else source, overrides)
