"""BCU application layer (pure, no rclpy): one bus cycle from plain inputs and the CanReceiver.

The BCU node and the batch engine both call `BcuApp.cycle`, so they compute the same numbers
(docs/INTERFACES.md, "ECU application layer"). This is where CAN signal units become the
control law's SI inputs: PedalTravel % -> 0..1, MotorSpeed rpm -> rad/s, and the VCU's regen
power allowance (kW) becomes a shaft torque limit at the present motor speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from ebus_bcu import bcu, rows
from ebus_bcu.bcu import frame_signals_row, initial_state
from ebus_bcu.params import BcuParams
from ebus_bcu.records import N_WHEELS, BcuOutputs, BcuState
from ebus_bcu.rows import (
    INPUT_SIZE,
    O_ABS_ACTIVE,
    O_VALVE_CMD,
    OUTPUT_SIZE,
    U_AVAIL_DRIVE,
    U_AVAIL_REGEN,
    U_AX,
    U_CHAMBER,
    U_DEMAND_DECEL,
    U_FAULT_FLAGS,
    U_MCU_VALID,
    U_MOTOR,
    U_MOTOR_SPEED,
    U_OMEGA,
    U_PEDAL,
    U_REGEN_ALLOWANCE,
    U_REGEN_ALLOWANCE_VALID,
    U_REGEN_ENABLE,
    U_SUPPLY,
    U_T,
    U_VCU_DEMAND_VALID,
    U_VEHICLE_MODE,
    U_YAW,
)
from ebus_bcu.stages.estimate import S_OFFSET
from ebus_bcu.strategies import STRATEGY_CODE
from ebus_msgs_py.rows import StepRows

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
    ``law`` is the full control-law output of the cycle (None when de-energised), built from
    its row ``law_row`` when read."""

    valve_cmd: tuple[int, int, int, int]
    abs_active: tuple[bool, bool, bool, bool]
    law_row: Any = field(default=None, compare=False, repr=False)

    @property
    def law(self) -> BcuOutputs | None:
        return None if self.law_row is None else rows.from_row(BcuOutputs, self.law_row)


#: What the valve lines read when the BCU is dead (node_stop): de-energised = inflate.
DEENERGISED = BcuIoOutputs((1, 1, 1, 1), (False, False, False, False))


_NO_VALUES: dict[str, float] = {}  # read only


def _values(rx: Any, name: str) -> tuple[bool, dict[str, float]]:
    """(valid, the frame's last values) for reading only: the receiver replaces its dict with
    every frame, it never changes one, so no copy is needed."""
    frame = rx[name]
    return bool(frame.valid and frame.values is not None), frame.values or _NO_VALUES


def put_inputs(u: Any, t_s: float, io: BcuIoInputs, rx: Any) -> None:
    """The control law's input row ``u`` (`rows.INPUTS`) from the I/O values and the
    E2E-checked frames."""
    demand_ok, dem = _values(rx, DEMAND_FRAME)
    allow_ok, alw = _values(rx, ALLOWANCE_FRAME)
    mcu_ok, mcu = _values(rx, MCU_FRAME)
    motor_speed = mcu.get("MotorSpeed", 0.0) * RPM_TO_RAD_S
    allowance = alw.get("RegenTorqueAllowance", 0.0)
    power_w = alw.get("RegenPowerAllowance", 0.0) * 1e3
    if abs(motor_speed) > MIN_POWER_LIMIT_SPEED_RAD_S:
        allowance = min(allowance, power_w / abs(motor_speed))
    bcu.check_inputs(io)
    u[U_T] = t_s
    for i in range(N_WHEELS):
        u[U_OMEGA + i] = float(io.wheel_speed_rad_s[i])
        u[U_CHAMBER + i] = float(io.chamber_pressure_pa[i])
    u[U_SUPPLY] = float(io.foot_valve_pressure_pa)
    u[U_AX] = float(io.accel_x_mps2)
    u[U_YAW] = float(io.yaw_rate_rad_s)
    u[U_PEDAL] = dem.get("PedalTravel", 0.0) / 100.0
    u[U_DEMAND_DECEL] = float(dem.get("DemandDecel", 0.0))
    u[U_VEHICLE_MODE] = float(int(dem.get("VehicleMode", 0)))
    u[U_VCU_DEMAND_VALID] = 1.0 if demand_ok else 0.0
    u[U_REGEN_ALLOWANCE] = float(max(allowance, 0.0))
    u[U_REGEN_ENABLE] = 1.0 if alw.get("RegenEnable", 0.0) else 0.0
    u[U_REGEN_ALLOWANCE_VALID] = 1.0 if allow_ok else 0.0
    u[U_MOTOR] = float(mcu.get("ActualTorque", 0.0))
    u[U_MOTOR_SPEED] = float(motor_speed)
    u[U_AVAIL_REGEN] = float(mcu.get("AvailRegenTorque", 0.0))
    u[U_AVAIL_DRIVE] = float(mcu.get("AvailDriveTorque", 0.0))
    u[U_FAULT_FLAGS] = float(int(mcu.get("FaultFlags", 0)))
    u[U_MCU_VALID] = 1.0 if mcu_ok else 0.0


class BcuApp:
    """Holds the BCU state between cycles, as its row (`rows.STATE`; ``state`` gives the
    record). The step runs compiled (numpy rows) when ``ebus_msgs_py.kernels.available()`` as
    the app is built, else interpreted (lists), with the same results."""

    def __init__(self, params: BcuParams, strategy: str | None = None) -> None:
        if strategy is not None and strategy != params.strategy:
            params = replace(params, strategy=strategy)
        self.params = params
        self._rows = StepRows(
            bcu.KERNEL, bcu.warm, initial_state(params), params, INPUT_SIZE, OUTPUT_SIZE
        )
        self.compiled = self._rows.compiled
        self._code = STRATEGY_CODE[params.strategy]
        self._last: list[float] | None = None  # the outputs row of the last cycle
        self._answer: tuple[BcuIoOutputs, dict[str, dict[str, float]]] | None = None
        self._answer_t_ns = -1

    @property
    def state(self) -> BcuState:
        """The BCU's state after the last cycle (a record built from its row)."""
        return rows.from_row(BcuState, self._rows.x)

    @property
    def last(self) -> BcuOutputs | None:
        """The control law's outputs of the last cycle (None before the first)."""
        return None if self._last is None else rows.from_row(BcuOutputs, self._last)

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
        put_inputs(self._rows.u, t_ns * 1e-9, inputs, rx)
        o = self._rows.run()
        self._last = o
        valves = tuple(int(o[O_VALVE_CMD + i]) for i in range(N_WHEELS))
        active = tuple(o[O_ABS_ACTIVE + i] != 0.0 for i in range(N_WHEELS))
        self._answer = (
            BcuIoOutputs(valves, active, o),  # type: ignore[arg-type]
            frame_signals_row(o, self._code),
        )
        self._answer_t_ns = t_ns
        return self._answer

    def counters(self) -> dict[str, float]:
        """Diagnostic counters of the control law."""
        o, x = self._last, self._rows.x
        return {
            "fallback_active": o[rows.O_FALLBACK] if o else 0.0,
            "fallback_entries": int(x[rows.BS_SUPERVISOR + rows.SV_ENTRIES]),  # supervise.py
            "fault_sensor_mask": o[rows.O_SENSOR_MASK] if o else 0.0,
            "mass_estimate_kg": o[rows.O_MASS] if o else self.params.mass_initial_kg,
            "accel_offset_mps2": float(x[rows.BS_ESTIMATOR + S_OFFSET]),
        }
