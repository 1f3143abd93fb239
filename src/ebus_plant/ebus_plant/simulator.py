"""The plant at the cycle level: one object the plant node and the batch engine both step.

Pure (no rclpy). Holds the plant state, parameters, road and driver model of one run and
advances one 10 ms bus cycle at a time at the plant's 1 kHz step, with the commands the ECUs
gave for that cycle. Also applies the sensor errors of the plant parameters (``sensor.*``:
noise, accelerometer offset), the scenario's sensor faults (sensor_stuck) and modulator faults
(modulator_fault) and supply cuts (supply_cut), and decides when the run is over (standstill
after braking, or duration_s).

A modulator fault replaces the valve command of its wheel from ``at_s`` on, at the plant's
1 kHz step, before the valve model (pneumatics.py: solenoid delays, hose): ``open_circuit``
reads inflate (both coils without current: the de-energised valve passes the foot-valve line),
``stuck_hold`` reads hold (armatures seized in hold; modelled as a hold command, so the seizure
takes effect after the solenoid delay, a few ms late).

A supply cut stops the compressor's delivery from ``at_s`` on (a failed compressor, or UN R13
Annex 13 para 5.1's supply cut off): from the first cycle that starts at or after it the plant
runs with ``brake.compressor_free_air_flow_m3_s`` = 0, to the end of the run (10 ms resolution).

Sensor noise is Gaussian, drawn once per cycle from a generator seeded by
``sensor.noise_seed``, in a fixed order (wheels fl..rr, accelerometer, yaw rate, chambers
fl..rr, foot valve): the graph and the batch engine see the same samples, and a lockstep run
stays bit-reproducible. Pressures stay >= 0 gauge (a sensor does not read below atmosphere)
and wheel speeds >= 0 (a passive sensor sees no direction).
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from ebus_msgs_py.can import matrix
from ebus_msgs_py.constants import CYCLE_S, VALVE_HOLD, VALVE_INFLATE
from ebus_plant import compiled
from ebus_plant.compiled import PlantCycle
from ebus_plant.driver import Driver
from ebus_plant.params import PlantParams
from ebus_plant.plant import Sensors, Truth, initial_state, sense, truth
from ebus_plant.road import road_from_spec

WHEEL_INDEX = {"fl": 0, "fr": 1, "rl": 2, "rr": 3}
STEPS_PER_CYCLE = 10  # 1 kHz plant step
STANDSTILL_MPS = 0.05  # speed below which the bus counts as stopped (assumed)
STANDSTILL_HOLD_S = 0.5  # the run ends this long after standstill (assumed)


BMS_FRAME = "BMS_Status"


def _tooth_frequency_speed(true_rad_s: float, noise_rad_s: float) -> float:
    """A bus ABS wheel-speed sensor is passive (inductive: a voltage at the pole wheel's tooth
    frequency) and sees no direction: it reads |omega| plus its noise, never below 0. (A
    stopped rear wheel rocks by micro-radians on its compliant half-shaft: it reads forward.)"""
    return max(abs(true_rad_s) + noise_rad_s, 0.0)


@dataclass(frozen=True)
class StuckSensor:
    wheel: int
    at_s: float


#: What a faulty modulator does whatever it is commanded (module docstring).
MODULATOR_FAULT_VALVE = {"open_circuit": VALVE_INFLATE, "stuck_hold": VALVE_HOLD}


@dataclass(frozen=True)
class ModulatorFault:
    wheel: int
    at_s: float
    valve: int  # the valve state it is stuck in (MODULATOR_FAULT_VALVE)

    @classmethod
    def from_spec(cls, f: Mapping[str, Any]) -> ModulatorFault:
        mode = f.get("mode", "open_circuit")
        if mode not in MODULATOR_FAULT_VALVE:
            raise ValueError(
                f"modulator_fault.mode: {mode!r} is not one of {sorted(MODULATOR_FAULT_VALVE)}"
            )
        return cls(WHEEL_INDEX[f["wheel"]], float(f["at_s"]), MODULATOR_FAULT_VALVE[mode])


class PlantSimulator:
    """One run of the plant, cycle by cycle."""

    def __init__(self, params: PlantParams, scenario: Mapping[str, Any], soc: float) -> None:
        self.params = params
        self.road = road_from_spec(scenario["road"], params.tyre_set)
        self.driver = Driver(scenario.get("driver") or {})
        self.duration_s = float(scenario["duration_s"])
        self.state = initial_state(params, float(scenario["initial_speed_kmh"]) / 3.6, soc)
        self.dt_s = CYCLE_S / STEPS_PER_CYCLE
        self.stuck: Sequence[StuckSensor] = tuple(
            StuckSensor(WHEEL_INDEX[f["wheel"]], float(f["at_s"]))
            for f in scenario.get("sensor_faults") or ()
        )
        self._stuck_value: dict[int, float] = {}
        self.modulator_faults: Sequence[ModulatorFault] = tuple(
            ModulatorFault.from_spec(f) for f in scenario.get("modulator_faults") or ()
        )
        cuts = [float(f["at_s"]) for f in scenario.get("supply_faults") or ()]
        self._supply_cut_at_s: float | None = min(cuts) if cuts else None  # None: none pending
        self._rng = random.Random(params.sensor_noise_seed)
        self._sensed: tuple[int, Sensors] | None = None  # (cycle, what the lines carry)
        self._braked = False
        self._stopped_since: float | None = None
        self.cycle = 0
        # the cycle (ebus_plant.cycle), compiled when numba is there (ebus_plant.compiled)
        self._cycle = PlantCycle(
            params,
            self.road,
            self.driver,
            self.modulator_faults,
            self.dt_s,
            self.state,
            compiled=compiled.available(),
        )

    @property
    def compiled(self) -> bool:
        """Whether this run's cycle runs compiled (the results are the same either way)."""
        return self._cycle.compiled

    @property
    def t_s(self) -> float:
        return self.cycle * CYCLE_S

    def advance_cycle(self, valve_cmd: Sequence[int], motor_torque_cmd_nm: float) -> None:
        """Integrate one bus cycle with the ECUs' commands (held over the cycle)."""
        if self._supply_cut_at_s is not None and self.t_s >= self._supply_cut_at_s - 1e-12:
            self._cut_supply()
        s = self.state
        valves = tuple(int(v) for v in valve_cmd)
        torque = float(motor_torque_cmd_nm)
        s = self._cycle.advance(s, valves, torque, self.t_s, STEPS_PER_CYCLE)
        self.state = s
        self.cycle += 1
        self._track_end()

    def _cut_supply(self) -> None:
        """The compressor delivers nothing from now on (the scenario's supply_cut)."""
        self._supply_cut_at_s = None
        self.params = replace(self.params, brake_compressor_free_air_flow_m3_s=0.0)
        self._cycle.set_params(self.params)

    def _track_end(self) -> None:
        s = self.state
        if s.pedal > 0:
            self._braked = True
        # a spinning bus (split mu without ABS) can pass vx = 0 while still sliding sideways
        moving = math.hypot(s.vx_mps, s.vy_mps) >= STANDSTILL_MPS or abs(s.yaw_rate_rad_s) > 0.01
        if self._braked and not moving:
            if self._stopped_since is None:
                self._stopped_since = self.t_s
        else:
            self._stopped_since = None

    def finished(self) -> bool:
        if self.t_s >= self.duration_s - 1e-9:
            return True
        return (
            self._stopped_since is not None
            and self.t_s - self._stopped_since >= STANDSTILL_HOLD_S - 1e-9
        )

    def sense(self) -> Sensors:
        """What the I/O lines carry now (sensor errors and faults applied; the same object for
        every call within a cycle)."""
        if self._sensed is None or self._sensed[0] != self.cycle:
            ideal = sense(self.state, self.params, self.road)
            self._sensed = (self.cycle, self._with_faults(self._with_errors(ideal)))
        return self._sensed[1]

    def _with_errors(self, out: Sensors) -> Sensors:
        p = self.params
        if not (
            p.sensor_wheel_speed_noise_rad_s
            or p.sensor_accel_bias_mps2
            or p.sensor_accel_noise_mps2
            or p.sensor_pressure_noise_pa
            or p.sensor_yaw_rate_noise_rad_s
        ):
            return out
        g, sp = self._rng.gauss, p.sensor_pressure_noise_pa
        wheels = tuple(
            _tooth_frequency_speed(w, g(0.0, p.sensor_wheel_speed_noise_rad_s))
            for w in out.wheel_speed_rad_s
        )
        accel = out.accel_x_mps2 + p.sensor_accel_bias_mps2 + g(0.0, p.sensor_accel_noise_mps2)
        yaw = out.yaw_rate_rad_s + g(0.0, p.sensor_yaw_rate_noise_rad_s)
        chambers = tuple(max(0.0, c + g(0.0, sp)) for c in out.chamber_pressure_pa)
        foot = max(0.0, out.foot_valve_pressure_pa + g(0.0, sp))
        # = dataclasses.replace(out, ...), built directly: replace costs several us a cycle
        return Sensors(
            wheel_speed_rad_s=wheels,
            chamber_pressure_pa=chambers,
            foot_valve_pressure_pa=foot,
            accel_x_mps2=accel,
            accel_y_mps2=out.accel_y_mps2,
            yaw_rate_rad_s=yaw,
            motor_angle_rad=out.motor_angle_rad,
            motor_speed_rad_s=out.motor_speed_rad_s,
            motor_torque_nm=out.motor_torque_nm,
            pedal=out.pedal,
            steer_rad=out.steer_rad,
            soc_pct=out.soc_pct,
            pack_voltage_v=out.pack_voltage_v,
            pack_discharge_current_a=out.pack_discharge_current_a,
            max_charge_power_w=out.max_charge_power_w,
            max_discharge_power_w=out.max_discharge_power_w,
        )

    def _with_faults(self, out: Sensors) -> Sensors:
        if not self.stuck:
            return out
        speeds = list(out.wheel_speed_rad_s)
        for f in self.stuck:
            if self.t_s >= f.at_s:
                value = self._stuck_value.setdefault(f.wheel, speeds[f.wheel])
                speeds[f.wheel] = value
        return replace(out, wheel_speed_rad_s=tuple(speeds))

    def truth(self) -> Truth:
        return truth(self.state, self.params, self.road)

    @staticmethod
    def bms_signals(sensors: Sensors) -> dict[str, float]:
        """BMS_Status signal values (DBC units) from the battery's sensor values.

        A real BMS reports its measurements saturated at the signal's range (the DBC's): so
        does this one (the ranges cover the pack's design envelope; saturation only shows in
        faults). Power limits are rounded DOWN to the signal's resolution: a limit is never
        reported higher than the battery allows.
        """
        sig = matrix().frame(BMS_FRAME).signals
        return {
            "BmsFault": 0,
            "SOC": sig["SOC"].saturate(sensors.soc_pct),
            "PackVoltage": sig["PackVoltage"].saturate(sensors.pack_voltage_v),
            "PackCurrent": sig["PackCurrent"].saturate(sensors.pack_discharge_current_a),
            "MaxChargePower": sig["MaxChargePower"].saturate(
                sensors.max_charge_power_w / 1000.0, floor=True
            ),
            "MaxDischargePower": sig["MaxDischargePower"].saturate(
                sensors.max_discharge_power_w / 1000.0, floor=True
            ),
        }
