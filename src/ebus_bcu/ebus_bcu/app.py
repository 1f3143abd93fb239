"""BCU application layer (pure, no rclpy): one bus cycle from plain inputs and the CanReceiver.

The BCU node and the batch engine both call `BcuApp.cycle`, so they compute the same numbers
(docs/INTERFACES.md, "ECU application layer"). This is where CAN signal units become the
control law's SI inputs: PedalTravel % -> 0..1, MotorSpeed rpm -> rad/s, and the VCU's regen
power allowance (kW) becomes a shaft torque limit at the present motor speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from ebus_bcu.bcu import frame_signals, initial_state, step
from ebus_bcu.params import BcuParams
from ebus_bcu.records import BcuInputs, BcuOutputs, BcuState
from ebus_bcu.stages import estimate

DEMAND_FRAME = "VCU_BrakeDemand"
ALLOWANCE_FRAME = "VCU_RegenAllowance"
MCU_FRAME = "MCU_Status"
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
MIN_POWER_LIMIT_SPEED_RAD_S = 1.0  # below it the power allowance does not bound the torque


@dataclass(frozen=True)
class BcuIoInputs:
    """The BCU's /io lines: wheel speeds (rad/s), chamber and foot-valve pressures (Pa gauge),
    body acceleration (m/s^2, x negative when braking) and yaw rate (rad/s)."""

    wheel_speed_rad_s: tuple[float, float, float, float]
    chamber_pressure_pa: tuple[float, float, float, float]
    foot_valve_pressure_pa: float
    accel_x_mps2: float
    accel_y_mps2: float
    yaw_rate_rad_s: float

    @classmethod
    def from_sensors(cls, s: Any) -> BcuIoInputs:
        """From ebus_plant's Sensors (or anything with the same attribute names)."""
        return cls(
            tuple(float(x) for x in s.wheel_speed_rad_s),
            tuple(float(x) for x in s.chamber_pressure_pa),
            float(s.foot_valve_pressure_pa),
            float(s.accel_x_mps2),
            float(s.accel_y_mps2),
            float(s.yaw_rate_rad_s),
        )


@dataclass(frozen=True)
class BcuIoOutputs:
    """/io/valve_cmd per wheel (+1 inflate, 0 hold, -1 exhaust) and the per-wheel ABS flags;
    ``law`` is the full control-law output of the cycle (None when de-energised)."""

    valve_cmd: tuple[int, int, int, int]
    abs_active: tuple[bool, bool, bool, bool]
    law: BcuOutputs | None = None


#: What the valve lines read when the BCU is dead (node_stop): de-energised = inflate.
DEENERGISED = BcuIoOutputs((1, 1, 1, 1), (False, False, False, False))


_NO_VALUES: dict[str, float] = {}  # read only


def _values(rx: Any, name: str) -> tuple[bool, dict[str, float]]:
    """(valid, the frame's last values) for reading only: the receiver replaces its dict with
    every frame, it never changes one, so no copy is needed."""
    frame = rx[name]
    return bool(frame.valid and frame.values is not None), frame.values or _NO_VALUES


def bcu_inputs(t_s: float, io: BcuIoInputs, rx: Any) -> BcuInputs:
    """The control law's inputs from the I/O values and the E2E-checked frames."""
    demand_ok, dem = _values(rx, DEMAND_FRAME)
    allow_ok, alw = _values(rx, ALLOWANCE_FRAME)
    mcu_ok, mcu = _values(rx, MCU_FRAME)
    motor_speed = mcu.get("MotorSpeed", 0.0) * RPM_TO_RAD_S
    allowance = alw.get("RegenTorqueAllowance", 0.0)
    power_w = alw.get("RegenPowerAllowance", 0.0) * 1e3
    if abs(motor_speed) > MIN_POWER_LIMIT_SPEED_RAD_S:
        allowance = min(allowance, power_w / abs(motor_speed))
    return BcuInputs(
        t_s=t_s,
        wheel_speed_rad_s=io.wheel_speed_rad_s,
        chamber_pressure_pa=io.chamber_pressure_pa,
        foot_valve_pressure_pa=io.foot_valve_pressure_pa,
        accel_x_mps2=io.accel_x_mps2,
        yaw_rate_rad_s=io.yaw_rate_rad_s,
        pedal_travel=dem.get("PedalTravel", 0.0) / 100.0,
        demand_decel_mps2=dem.get("DemandDecel", 0.0),
        vehicle_mode=int(dem.get("VehicleMode", 0)),
        vcu_demand_valid=demand_ok,
        regen_allowance_nm=max(allowance, 0.0),
        regen_enable=bool(alw.get("RegenEnable", 0.0)),
        regen_allowance_valid=allow_ok,
        mcu_actual_torque_nm=mcu.get("ActualTorque", 0.0),
        mcu_motor_speed_rad_s=motor_speed,
        mcu_avail_regen_nm=mcu.get("AvailRegenTorque", 0.0),
        mcu_avail_drive_nm=mcu.get("AvailDriveTorque", 0.0),
        mcu_fault_flags=int(mcu.get("FaultFlags", 0)),
        mcu_valid=mcu_ok,
    )


class BcuApp:
    """Holds the BCU state between cycles."""

    def __init__(self, params: BcuParams, strategy: str | None = None) -> None:
        if strategy is not None and strategy != params.strategy:
            params = replace(params, strategy=strategy)
        self.params = params
        estimate.prepare(params)  # the compiled estimate stage loaded before the first cycle
        self.state: BcuState = initial_state(params)
        self.last: BcuOutputs | None = None
        self.last_inputs: BcuInputs | None = None
        self._answer: tuple[BcuIoOutputs, dict[str, dict[str, float]]] | None = None
        self._answer_t_ns = -1

    def cycle(
        self, n: int, t_ns: int, inputs: BcuIoInputs, rx: Any
    ) -> tuple[BcuIoOutputs, dict[str, dict[str, float]]]:
        """Cycle ``n`` at ``t_ns``; ``rx`` is the BCU's CanReceiver, fed and polled.

        ``t_ns`` is the time stamp of the sensor sample (the simulator's time base). A realtime
        BCU whose timer ticks twice before the plant's next sample repeats its last answer
        instead of stepping the law on a sample it has seen (a zero time step); after a missed
        tick it steps over the real interval (`ebus_bcu.stages.estimate.sample_interval_s`).
        """
        if self._answer is not None and t_ns == self._answer_t_ns:
            return self._answer
        law_in = bcu_inputs(t_ns * 1e-9, inputs, rx)
        self.state, out = step(self.state, law_in, self.params)
        self.last, self.last_inputs = out, law_in
        self._answer = (
            BcuIoOutputs(out.valve_cmd, out.abs_active, out),
            frame_signals(out, self.params),
        )
        self._answer_t_ns = t_ns
        return self._answer

    def counters(self) -> dict[str, float]:
        """Diagnostic counters of the control law."""
        o = self.last
        return {
            "fallback_active": float(o.fallback_active) if o else 0.0,
            "fallback_entries": self.state.supervisor.entries,  # after start-up (supervise.py)
            "fault_sensor_mask": float(o.fault_sensor_mask) if o else 0.0,
            "mass_estimate_kg": o.mass_estimate_kg if o else self.params.mass_initial_kg,
            "accel_offset_mps2": self.state.estimator.accel_offset_mps2,
        }
