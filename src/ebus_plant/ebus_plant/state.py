"""The plant's state and inputs: the records ``plant.step`` and the cycle (``cycle.py``) share.

A leaf module (it imports no other module of the plant), so that the cycle's state layout,
generated from ``PlantState``'s field list, and ``plant.py``, which runs that cycle, do not
import each other. Units in the names; sign conventions in ``plant.py``'s docstring.
"""

from __future__ import annotations

from typing import NamedTuple

from ebus_msgs_py.constants import VALVE_INFLATE

Quad = tuple[float, float, float, float]

INFLATE = VALVE_INFLATE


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
    yaw_rate_rad_s: float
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
    battery_discharge_current_a: float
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
    battery_net_discharge_energy_j: float  # integral of V * I dt, positive = net discharge
    battery_charged_energy_j: float  # integral of the charging part only (>= 0, gross)
    motor_speed_rad_s: float  # rotor; the differential carrier turns at this / (i_g i_0)
    halfshaft_twist_rad: tuple[float, float]  # (left, right), motor side ahead of the wheel +
    halfshaft_torque_nm: float  # each half-shaft (equal: open differential), driving +
    driveline_damping_work_j: float
    motor_loss_work_j: float  # electrical - mechanical, >= 0, both directions
    chamber_temperature_k: Quad
    valve_state: tuple[int, int, int, int]  # acting on the chambers (the armatures' positions)
    solenoid_pending_s: tuple[float, ...]  # (hold, exhaust) per wheel: coil != armature for
    valve_cmd_line: tuple[int, ...]  # commands in the hose, 4 per step, oldest first
    reservoir_pressure_pa: float
    compressor_on: bool
    air_used_kg: float  # drawn from the reservoir by the chambers, cumulative
