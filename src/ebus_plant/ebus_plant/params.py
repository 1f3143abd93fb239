"""Plant parameters: one frozen dataclass, loaded from a ROS 2 --params-file YAML or a mapping.

Every field is a named physical parameter with its unit in the name. The ROS parameter name is
the field name with its first underscore turned into a dot (``vehicle_mass_kg`` <->
``vehicle.mass_kg``); the group prefixes are listed in ``GROUPS``. Values and their sources live
in ebus_abs_ws/params/plant_laden.yaml and plant_unladen.yaml; this module only knows the
physical ranges and units (`ebus_msgs_py.params`, the one loader). A missing, non-numeric, NaN
or out-of-range value raises ``ParameterError`` naming the ROS parameter: the plant never runs
on a NaN.

Pressures are gauge (0 = atmosphere) unless the name ends in ``_abs_pa``.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from ebus_msgs_py import params as _params
from ebus_msgs_py.constants import WHEELS
from ebus_msgs_py.params import ParameterError, param

from .road import TYRE_SETS

GROUPS = (
    "vehicle",
    "wheel",
    "tyre",
    "brake",
    "motor",
    "driveline",
    "battery",
    "driver",
    "sensor",
    "solver",
)
NODE_NAME = "plant"


def _p(lo: float, hi: float, desc: str, *, lo_ok: bool = False, **kw: Any) -> Any:
    """A parameter field: physical range (lo exclusive unless lo_ok), description."""
    return param(desc, lo, hi, lo_open=not lo_ok, **kw)


@dataclass(frozen=True)
class PlantParams:
    """All plant parameters (SI). Sign conventions: see ebus_plant.plant."""

    NODE = NODE_NAME
    DOTTED = True  # ROS names vehicle.mass_kg (class attributes, not annotated: not fields)

    # --- body
    vehicle_mass_kg: float = _p(1000.0, 40000.0, "total vehicle mass")
    vehicle_yaw_inertia_kg_m2: float = _p(1000.0, 2.0e6, "yaw moment of inertia about the CG")
    vehicle_wheelbase_m: float = _p(1.0, 10.0, "wheelbase L")
    vehicle_cg_to_front_axle_m: float = _p(0.0, 10.0, "CG to front axle distance a")
    vehicle_cg_height_m: float = _p(0.1, 3.0, "CG height above ground")
    vehicle_track_front_m: float = _p(0.5, 3.0, "front track B_F")
    vehicle_track_rear_m: float = _p(0.5, 3.0, "rear track B_R (between twin-tyre centres)")
    vehicle_drag_coefficient: float = _p(0.0, 2.0, "aerodynamic drag coefficient C_D", unit="1")
    vehicle_frontal_area_m2: float = _p(0.0, 20.0, "frontal area A")
    vehicle_air_density_kg_m3: float = _p(0.5, 1.5, "air density rho")
    vehicle_rolling_resistance_coefficient: float = _p(
        0.0, 0.05, "rolling resistance coefficient f_r", unit="1", lo_ok=True
    )
    vehicle_gravity_mps2: float = _p(9.7, 9.9, "gravitational acceleration g")
    # --- wheels and tyres
    wheel_radius_m: float = _p(0.2, 1.0, "tyre rolling radius r")
    wheel_front_inertia_kg_m2: float = _p(0.1, 200.0, "front wheel spin inertia (tyre, rim, disc)")
    wheel_rear_inertia_kg_m2: float = _p(0.1, 200.0, "rear (twin) wheel spin inertia")
    tyre_lateral_slip_scale_front: float = _p(
        0.01, 1.0, "front lateral slip = scale * tan(slip angle), rolling", unit="1"
    )
    tyre_lateral_slip_scale_rear: float = _p(
        0.01, 1.0, "rear (twin) lateral slip = scale * tan(slip angle), rolling", unit="1"
    )
    tyre_relaxation_length_m: float = _p(0.0, 2.0, "longitudinal relaxation length", lo_ok=True)
    tyre_relaxation_fade_speed_mps: float = _p(
        0.01, 10.0, "below this speed the relaxation lag fades out"
    )
    tyre_min_slip_speed_mps: float = _p(0.01, 5.0, "slip denominator floor v_eps")
    tyre_set: str = param(
        "tyre set of the road surfaces (ebus_abs_ws/params/surfaces.yaml)", choices=TYRE_SETS
    )
    # --- pneumatic brakes
    brake_full_pedal_pressure_pa: float = _p(1.0e5, 1.2e6, "foot-valve output at full pedal")
    brake_threshold_pressure_pa: float = _p(0.0, 2.0e5, "push-out pressure P_thr", lo_ok=True)
    brake_torque_gain_front_nm_per_pa: float = _p(0.0, 1.0, "front K_b")
    brake_torque_gain_rear_nm_per_pa: float = _p(0.0, 1.0, "rear K_b")
    brake_rated_max_torque_nm: float = _p(1000.0, 1.0e5, "rated maximum torque of one brake")
    brake_chamber_volume_m3: float = _p(1.0e-5, 1.0e-2, "chamber plus hose volume V")
    brake_valve_discharge_coefficient: float = _p(0.0, 1.0, "modulator orifice C_d", unit="1")
    brake_valve_inflate_area_m2: float = _p(0.0, 1.0e-3, "inflate orifice area A_p")
    brake_valve_exhaust_area_m2: float = _p(0.0, 1.0e-3, "exhaust orifice area")
    brake_air_gas_constant_j_kg_k: float = _p(280.0, 295.0, "specific gas constant of air R")
    brake_air_heat_capacity_ratio: float = _p(1.0, 1.7, "heat capacity ratio gamma", unit="1")
    brake_air_temperature_k: float = _p(200.0, 400.0, "supply air temperature T")
    brake_atmospheric_pressure_abs_pa: float = _p(5.0e4, 1.2e5, "atmospheric pressure")
    brake_line_dead_time_s: float = _p(
        0.0, 0.2, "foot valve -> modulator line dead time", lo_ok=True
    )
    # as built: each brake's torque gain / nominal K_b (brake factor C*, lining friction); the
    # plant only: the BCU is calibrated with the nominal K_b (ebus_abs_ws/params/bcu.yaml)
    brake_as_built_factor_fl: float = _p(0.5, 1.5, "front-left brake as built / nominal", unit="1")
    brake_as_built_factor_fr: float = _p(0.5, 1.5, "front-right brake as built / nominal", unit="1")
    brake_as_built_factor_rl: float = _p(0.5, 1.5, "rear-left brake as built / nominal", unit="1")
    brake_as_built_factor_rr: float = _p(0.5, 1.5, "rear-right brake as built / nominal", unit="1")
    brake_solenoid_pull_in_s: float = _p(
        0.0, 0.2, "modulator solenoid pull-in delay (energised -> armature moved)", lo_ok=True
    )
    brake_solenoid_drop_out_s: float = _p(
        0.0, 0.2, "modulator solenoid drop-out delay (de-energised -> armature back)", lo_ok=True
    )
    brake_modulator_line_delay_s: float = _p(
        0.0, 0.1, "modulator -> chamber hose transport delay of a valve switch", lo_ok=True
    )
    brake_reservoir_volume_m3: float = _p(1.0e-3, 1.0, "service reservoir volume")
    brake_reservoir_initial_pressure_pa: float = _p(
        0.0, 2.0e6, "service reservoir pressure at the start of a run", lo_ok=True
    )
    brake_compressor_cut_in_pressure_pa: float = _p(
        0.0, 2.0e6, "governor cut-in: the compressor starts below it", lo_ok=True
    )
    brake_compressor_cut_out_pressure_pa: float = _p(
        0.0, 2.0e6, "governor cut-out: the compressor stops at it"
    )
    brake_compressor_free_air_flow_m3_s: float = _p(
        0.0,
        0.1,
        "compressor delivery, free air (atmospheric pressure, supply temperature)",
        lo_ok=True,
    )
    # --- motor and driveline
    motor_max_torque_nm: float = _p(1.0, 2.0e4, "motor torque limit below base speed")
    motor_max_power_w: float = _p(1.0e3, 1.0e6, "motor power limit above base speed")
    motor_torque_time_constant_s: float = _p(1.0e-4, 0.2, "first-order torque response tau_m")
    motor_efficiency_loss_ratio_min: float = _p(
        0.0, 0.5, "efficiency map: floor rho_0 of 1/eta - 1", unit="1", lo_ok=True
    )
    motor_efficiency_loss_ratio_low_speed: float = _p(
        0.0, 1.0, "efficiency map: low-speed term rho_s of 1/eta - 1", unit="1", lo_ok=True
    )
    motor_efficiency_low_speed_rad_s: float = _p(
        0.0, 1000.0, "efficiency map: speed omega_s where the low-speed term halves"
    )
    motor_efficiency_loss_ratio_torque: float = _p(
        0.0, 2.0, "efficiency map: torque term beta of 1/eta - 1", unit="1", lo_ok=True
    )
    motor_efficiency_best_torque_fraction: float = _p(
        0.0, 1.0, "efficiency map: torque fraction tau_o of T_max at best efficiency", unit="1"
    )
    motor_inertia_kg_m2: float = _p(
        0.0, 10.0, "rotor + gearbox inertia at the motor shaft J_m", lo_ok=True
    )
    motor_regen_fade_full_speed_rad_s: float = _p(0.0, 500.0, "full regen torque above this speed")
    motor_regen_fade_zero_speed_rad_s: float = _p(
        0.0, 500.0, "no regen torque below this speed", lo_ok=True
    )
    driveline_gearbox_ratio: float = _p(0.1, 20.0, "gearbox ratio i_g", unit="1")
    driveline_final_drive_ratio: float = _p(0.1, 20.0, "final drive ratio i_0", unit="1")
    driveline_halfshaft_stiffness_nm_per_rad: float = _p(
        1.0e3, 1.0e7, "torsional stiffness k of each rear half-shaft (differential to wheel)"
    )
    driveline_halfshaft_damping_nm_s_per_rad: float = _p(
        1.0, 1.0e5, "torsional damping c of each rear half-shaft"
    )
    # --- battery
    battery_capacity_ah: float = _p(1.0, 5000.0, "pack capacity")
    battery_internal_resistance_ohm: float = _p(0.0, 5.0, "pack internal resistance R_int")
    battery_ocv_table_v: tuple[float, ...] = _p(
        1.0, 2000.0, "open-circuit voltage at SOC 0, 0.1, ..., 1 (non-decreasing)", length=11
    )
    battery_max_charge_power_w: float = _p(0.0, 2.0e6, "charge power limit (terminals)", lo_ok=True)
    battery_max_discharge_power_w: float = _p(0.0, 2.0e6, "discharge power limit (terminals)")
    battery_max_charge_current_a: float = _p(0.0, 5000.0, "charge current limit", lo_ok=True)
    battery_max_discharge_current_a: float = _p(0.0, 5000.0, "discharge current limit")
    # --- driver model and steering system
    driver_steer_rate_max_rad_s: float = _p(0.0, 5.0, "road-wheel steering rate limit")
    driver_steer_max_rad: float = _p(0.0, 1.0, "road-wheel steering angle limit")
    driver_preview_time_s: float = _p(0.0, 5.0, "lane_keep preview time", lo_ok=True)
    driver_preview_min_m: float = _p(0.5, 100.0, "lane_keep minimum preview distance")
    driver_lateral_gain: float = _p(
        0.0, 10.0, "lane_keep gain on the pure-pursuit angle", unit="1", lo_ok=True
    )
    driver_yaw_rate_gain_s: float = _p(0.0, 5.0, "lane_keep yaw-rate damping", lo_ok=True)
    driver_reaction_s: float = _p(
        0.0,
        1.0,
        "lane_keep reaction delay: the driver acts on what was seen that long ago",
        lo_ok=True,
    )
    driver_steering_ratio: float = _p(
        1.0, 50.0, "steering-wheel angle / road-wheel angle (what UN R13 5.3.7 limits)", unit="1"
    )
    # --- sensor errors on the BCU's I/O lines (realistic by default; 0: ideal, as the paper simulates)
    sensor_wheel_speed_noise_rad_s: float = _p(
        0.0, 10.0, "wheel-speed sensor noise, standard deviation per sample", lo_ok=True
    )
    sensor_accel_bias_mps2: float = _p(
        -2.0, 2.0, "longitudinal accelerometer offset (+ reads less deceleration)", lo_ok=True
    )
    sensor_accel_noise_mps2: float = _p(
        0.0, 5.0, "longitudinal accelerometer noise, standard deviation", lo_ok=True
    )
    sensor_pressure_noise_pa: float = _p(
        0.0, 1.0e5, "chamber and foot-valve pressure sensor noise, standard deviation", lo_ok=True
    )
    sensor_yaw_rate_noise_rad_s: float = _p(
        0.0, 1.0, "yaw-rate sensor noise, standard deviation", lo_ok=True
    )
    sensor_noise_seed: int = _p(0, 2**31 - 1, "seed of the sensor noise", lo_ok=True, unit="1")
    # --- integration
    solver_pneumatic_substeps: int = _p(
        1, 100, "pneumatic sub-steps per plant step", lo_ok=True, unit="1"
    )

    def __post_init__(self) -> None:
        _params.check(self)
        ocv = self.battery_ocv_table_v
        if any(b < a for a, b in itertools.pairwise(ocv)):
            raise ParameterError(f"plant.battery.ocv_table_v = {ocv!r}: must be non-decreasing")
        if self.vehicle_cg_to_front_axle_m >= self.vehicle_wheelbase_m:
            raise ParameterError(
                f"plant.vehicle.cg_to_front_axle_m = {self.vehicle_cg_to_front_axle_m!r}: must be "
                f"below plant.vehicle.wheelbase_m = {self.vehicle_wheelbase_m!r} m"
            )
        if self.motor_regen_fade_zero_speed_rad_s >= self.motor_regen_fade_full_speed_rad_s:
            raise ParameterError(
                "plant.motor.regen_fade_zero_speed_rad_s = "
                f"{self.motor_regen_fade_zero_speed_rad_s!r}: must be below "
                "plant.motor.regen_fade_full_speed_rad_s = "
                f"{self.motor_regen_fade_full_speed_rad_s!r} rad/s"
            )
        if self.brake_compressor_cut_in_pressure_pa >= self.brake_compressor_cut_out_pressure_pa:
            raise ParameterError(
                "plant.brake.compressor_cut_in_pressure_pa = "
                f"{self.brake_compressor_cut_in_pressure_pa!r}: must be below "
                "plant.brake.compressor_cut_out_pressure_pa = "
                f"{self.brake_compressor_cut_out_pressure_pa!r} Pa"
            )
        for wheel, gain in zip(WHEELS, self.brake_gain_nm_per_pa, strict=True):
            t_full = gain * (self.brake_full_pedal_pressure_pa - self.brake_threshold_pressure_pa)
            if t_full > self.brake_rated_max_torque_nm:
                axle = "front" if wheel.startswith("f") else "rear"
                raise ParameterError(
                    f"plant.brake.torque_gain_{axle}_nm_per_pa x plant.brake.as_built_factor_"
                    f"{wheel} = {gain!r}: gives {t_full:.0f} N m at full pedal, above "
                    f"plant.brake.rated_max_torque_nm = {self.brake_rated_max_torque_nm:.0f} N m"
                )

    @property
    def brake_gain_nm_per_pa(self) -> tuple[float, float, float, float]:
        """Torque gain of each brake as built (fl, fr, rl, rr): nominal K_b x as-built factor.

        The one place the per-wheel gain is computed (the pneumatics and the checks use it).
        """
        kf = self.brake_torque_gain_front_nm_per_pa
        kr = self.brake_torque_gain_rear_nm_per_pa
        return (
            kf * self.brake_as_built_factor_fl,
            kf * self.brake_as_built_factor_fr,
            kr * self.brake_as_built_factor_rl,
            kr * self.brake_as_built_factor_rr,
        )

    @property
    def driveline_ratio(self) -> float:
        """Motor speed / differential carrier speed, i_g * i_0."""
        return self.driveline_gearbox_ratio * self.driveline_final_drive_ratio

    @cached_property
    def static_axle_load_n(self) -> tuple[float, float]:
        """Static (front, rear) axle loads."""
        w = self.vehicle_mass_kg * self.vehicle_gravity_mps2
        a = self.vehicle_cg_to_front_axle_m
        big_l = self.vehicle_wheelbase_m
        return (w * (big_l - a) / big_l, w * a / big_l)


def ros_name(field_name: str) -> str:
    """``vehicle_mass_kg`` -> ``vehicle.mass_kg``."""
    return _params.ros_name(PlantParams, field_name)


def load_plant_params(
    source: str | Path | Mapping[str, Any], overrides: Mapping[str, Any] | None = None
) -> PlantParams:
    """Load parameters from a --params-file YAML path or a mapping (`ebus_msgs_py.params.load`).

    The mapping may be the whole file (``{plant: {ros__parameters: {...}}}``), the
    ``ros__parameters`` mapping nested by group, or flat dotted ROS names; ``overrides`` (flat
    dotted names) replace single values. Unknown names are refused (a misspelt parameter must not
    silently fall back to nothing).
    """
    return _params.load(PlantParams, source, overrides)


def to_ros_parameters(params: PlantParams) -> dict[str, Any]:
    """Flat dict of ROS parameter names -> values (tables as lists), in declaration order."""
    return _params.to_ros(params)


def parameter_descriptions() -> dict[str, dict[str, Any]]:
    """ROS name -> {description, unit, lo, hi, lo_inclusive, kind} (see ebus_msgs_py.params)."""
    return {
        name: {
            "description": s.description,
            "unit": s.unit,
            "lo": s.lo,
            "hi": s.hi,
            "lo_inclusive": not s.lo_open,
            "kind": s.kind,
        }
        for name, s in _params.specs(PlantParams).items()
    }


def default_params_path(load: str = "laden") -> Path:
    """Path of the shipped parameter file for ``load`` (laden | unladen) in the source tree."""
    if load not in ("laden", "unladen"):
        raise ParameterError(f"vehicle load must be 'laden' or 'unladen', got {load!r}")
    return _params.source_tree_file(__file__, f"plant_{load}.yaml")
