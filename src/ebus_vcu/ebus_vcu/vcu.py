"""Vehicle control unit: pedal travel to brake demand, regen allowance, vehicle mode.

Pure Python (no rclpy): the VCU node and the batch engine call the same step once per bus
cycle. Outputs are the application signals of VCU_BrakeDemand and VCU_RegenAllowance (the
CanTransmitter adds CRC and alive counter).

The cycle is `vcu_cycle`: a kernel (ebus_msgs_py.kernels) written once in numba's subset of
Python over flat float rows (the `VcuState` row, the `VcuInputRow` and `VcuOutputRow` rows of
this module), run compiled, or interpreted on lists with the same results bit for bit
(``EBUS_COMPILED=0``, or without numba). The VCU's application (app.py) runs it on its rows once
a cycle; ``step(state, inputs, params) -> (state, outputs)`` runs it on the records (tests,
tools). The DBC ranges and resolutions of its signals are constants read from the CAN matrix at
import (a compiled kernel freezes them; the DBC file is in its cache key).

Brake demand: pedal travel ``p`` (0..1, /io/pedal) maps to a demanded deceleration (m/s^2,
positive = slowing down)::

    x = clip((p - pedal_deadband) / (pedal_saturation - pedal_deadband), 0, 1)
    demand = max_decel_mps2 * x ** pedal_curve_exponent

A pedal reading outside 0..1 is rejected and counted; the last valid reading stands in (a brake
demand must not vanish on one bad sample).

Regen allowance (shaft torque magnitude N m and electrical power W): the calibrated maxima, the
power capped by the BMS's MaxChargePower, times an SOC factor falling linearly from 1 at
``soc_derate_start_pct`` to 0 at ``soc_full_pct``. Zero, with RegenEnable 0, when the BMS frame
is not E2E-valid or reports BmsFault.

Vehicle mode (DBC VehicleMode): 2 standstill below the standstill speed (BCU_Status reference
speed, else MCU_Status motor speed; an unknown speed is never standstill), else 1 brake when the
pedal is beyond the dead band, else 0 drive.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, make_dataclass
from typing import Any

import numpy as np

from ebus_msgs_py import can as _can
from ebus_msgs_py import e2e as _e2e
from ebus_msgs_py import frame_rows, kernels, rows
from ebus_msgs_py.e2e import E2EStatus
from ebus_msgs_py.frame_rows import E2E_OK, frame_fields, put_frame, saturate, signal_bounds
from ebus_msgs_py.rows import params_view
from ebus_vcu import params as _params_module
from ebus_vcu.params import VcuParams

BRAKE_DEMAND_FRAME = "VCU_BrakeDemand"
REGEN_FRAME = "VCU_RegenAllowance"
MODE_DRIVE, MODE_BRAKE, MODE_STANDSTILL = 0, 1, 2
_KMH = 3.6
_RAD_S_PER_RPM = 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class VcuState:
    pedal: float = 0.0  # last valid pedal travel 0..1
    rejected_pedal: int = 0  # readings outside 0..1 (or non-finite) refused
    cycles: int = 0


@dataclass(frozen=True)
class VcuInputs:
    """One cycle's inputs: pedal travel (0..1, /io/pedal axes[0]) and the E2E-checked values
    and receiver verdicts of BMS_Status, BCU_Status and MCU_Status (DBC physical units)."""

    pedal: float
    bms: Mapping[str, float] | None
    bms_status: E2EStatus
    bcu: Mapping[str, float] | None = None
    bcu_status: E2EStatus = E2EStatus.NO_DATA
    mcu: Mapping[str, float] | None = None
    mcu_status: E2EStatus = E2EStatus.NO_DATA

    @classmethod
    def from_rx(cls, pedal: float, rx: Any) -> VcuInputs:
        """From a CanReceiver of the VCU (``rx[name].values`` / ``.status``)."""
        return cls(
            pedal,
            rx["BMS_Status"].values,
            rx["BMS_Status"].status,
            rx["BCU_Status"].values,
            rx["BCU_Status"].status,
            rx["MCU_Status"].values,
            rx["MCU_Status"].status,
        )


@dataclass(frozen=True)
class VcuOutputs:
    brake_demand: dict[str, float]  # VCU_BrakeDemand application signals
    regen_allowance: dict[str, float]  # VCU_RegenAllowance application signals
    mode: int
    demand_decel_mps2: float
    regen_torque_nm: float
    regen_power_w: float


# --- the rows ---------------------------------------------------------------------------------


#: the signals the step reads of each received frame
BMS_SIGNALS = ("BmsFault", "SOC", "MaxChargePower")
BCU_SIGNALS = ("VehicleRefSpeed",)
MCU_SIGNALS = ("MotorSpeed",)
#: the application signals of the frames it sends (the sender adds CRC and AliveCounter)
BRAKE_SIGNALS = ("VehicleMode", "PedalTravel", "DemandDecel")
REGEN_SIGNALS = ("RegenEnable", "RegenTorqueAllowance", "RegenPowerAllowance")


#: The inputs row: what `VcuInputs` carries.
VcuInputRow = make_dataclass(
    "VcuInputRow",
    [
        ("pedal", "float"),
        *frame_fields("bms", BMS_SIGNALS),
        *frame_fields("bcu", BCU_SIGNALS),
        *frame_fields("mcu", MCU_SIGNALS),
    ],
    frozen=True,
    namespace={"__module__": __name__},
)
#: The outputs row: what `VcuOutputs` carries, the frames' signals by name.
VcuOutputRow = make_dataclass(
    "VcuOutputRow",
    [
        *((f"brake_{name}", "float") for name in BRAKE_SIGNALS),
        *((f"regen_{name}", "float") for name in REGEN_SIGNALS),
        ("mode", "int"),
        ("demand_decel_mps2", "float"),
        ("regen_torque_nm", "float"),
        ("regen_power_w", "float"),
    ],
    frozen=True,
    namespace={"__module__": __name__},
)

_S, _U, _O = rows.layout(VcuState), rows.layout(VcuInputRow), rows.layout(VcuOutputRow)
STATE_SIZE, INPUT_SIZE, OUTPUT_SIZE = _S.size, _U.size, _O.size
VS_PEDAL = _S.at("pedal")
VS_REJECTED = _S.at("rejected_pedal")
VS_CYCLES = _S.at("cycles")
U_PEDAL = _U.at("pedal")
U_BMS_NONE = _U.at("bms_none")
U_BMS_STATUS = _U.at("bms_status")
U_BMS_FAULT = _U.at("bms_BmsFault")
U_SOC = _U.at("bms_SOC")
U_MAX_CHARGE_POWER = _U.at("bms_MaxChargePower")
U_BCU_NONE = _U.at("bcu_none")
U_BCU_STATUS = _U.at("bcu_status")
U_VEHICLE_REF_SPEED = _U.at("bcu_VehicleRefSpeed")
U_MCU_NONE = _U.at("mcu_none")
U_MCU_STATUS = _U.at("mcu_status")
U_MOTOR_SPEED = _U.at("mcu_MotorSpeed")
O_VEHICLE_MODE = _O.at("brake_VehicleMode")
O_PEDAL_TRAVEL = _O.at("brake_PedalTravel")
O_DEMAND_DECEL = _O.at("brake_DemandDecel")
O_REGEN_ENABLE = _O.at("regen_RegenEnable")
O_REGEN_TORQUE_ALLOWANCE = _O.at("regen_RegenTorqueAllowance")
O_REGEN_POWER_ALLOWANCE = _O.at("regen_RegenPowerAllowance")
O_MODE = _O.at("mode")
O_DEMAND_DECEL_MPS2 = _O.at("demand_decel_mps2")
O_REGEN_TORQUE = _O.at("regen_torque_nm")
O_REGEN_POWER = _O.at("regen_power_w")
#: (name, offset) of every signal of the frames sent in the outputs row, of the frames received
#: in the inputs row
BRAKE_AT = tuple((name, _O.at(f"brake_{name}")) for name in BRAKE_SIGNALS)
REGEN_AT = tuple((name, _O.at(f"regen_{name}")) for name in REGEN_SIGNALS)
BMS_AT = tuple((name, _U.at(f"bms_{name}")) for name in BMS_SIGNALS)
BCU_AT = tuple((name, _U.at(f"bcu_{name}")) for name in BCU_SIGNALS)
MCU_AT = tuple((name, _U.at(f"mcu_{name}")) for name in MCU_SIGNALS)


SIG_DEMAND_DECEL = signal_bounds(BRAKE_DEMAND_FRAME, "DemandDecel")
SIG_REGEN_TORQUE = signal_bounds(REGEN_FRAME, "RegenTorqueAllowance")
SIG_REGEN_POWER = signal_bounds(REGEN_FRAME, "RegenPowerAllowance")


def put_inputs(
    u: Any,
    pedal: float,
    bms: Any,
    bms_status: E2EStatus,
    bcu: Any = None,
    bcu_status: E2EStatus = E2EStatus.NO_DATA,
    mcu: Any = None,
    mcu_status: E2EStatus = E2EStatus.NO_DATA,
) -> None:
    """The inputs row ``u`` (`VcuInputRow`) of one cycle (`VcuInputs`' fields)."""
    u[U_PEDAL] = float(pedal)
    put_frame(u, U_BMS_NONE, BMS_AT, bms, bms_status)
    put_frame(u, U_BCU_NONE, BCU_AT, bcu, bcu_status)
    put_frame(u, U_MCU_NONE, MCU_AT, mcu, mcu_status)


def inputs_row(inputs: VcuInputs) -> list[float]:
    """The inputs row of record ``inputs``."""
    u = [0.0] * INPUT_SIZE
    put_inputs(
        u,
        inputs.pedal,
        inputs.bms,
        inputs.bms_status,
        inputs.bcu,
        inputs.bcu_status,
        inputs.mcu,
        inputs.mcu_status,
    )
    return u


def outputs_of(o: Any) -> VcuOutputs:
    """The `VcuOutputs` record of the outputs row ``o``."""
    return VcuOutputs(
        brake_demand={name: float(o[i]) for name, i in BRAKE_AT},
        regen_allowance={name: float(o[i]) for name, i in REGEN_AT},
        mode=int(o[O_MODE]),
        demand_decel_mps2=float(o[O_DEMAND_DECEL_MPS2]),
        regen_torque_nm=float(o[O_REGEN_TORQUE]),
        regen_power_w=float(o[O_REGEN_POWER]),
    )


def initial_state(params: VcuParams | None = None) -> VcuState:
    return VcuState()


# --- the laws (row code: ``params`` is a VcuParams or its view) -------------------------------


def pedal_to_decel(pedal: float, params: VcuParams) -> float:
    """Demanded deceleration m/s^2 (positive slows) for pedal travel 0..1; see module doc."""
    span = params.pedal_saturation - params.pedal_deadband
    x = min(max((pedal - params.pedal_deadband) / span, 0.0), 1.0)
    return params.max_decel_mps2 * x**params.pedal_curve_exponent


def soc_factor(soc_pct: float, params: VcuParams) -> float:
    """1 up to the derate start, linear to 0 at full SOC, 0 above."""
    lo, hi = params.soc_derate_start_pct, params.soc_full_pct
    if soc_pct <= lo:
        return 1.0
    if soc_pct >= hi:
        return 0.0
    return (hi - soc_pct) / (hi - lo)


def allowance(u: Any, params: VcuParams) -> tuple[float, float]:
    """(torque N m, power W) the VCU grants on the inputs row ``u``; (0, 0) without a valid,
    fault-free BMS frame."""
    if u[U_BMS_STATUS] != E2E_OK or u[U_BMS_NONE] != 0.0 or u[U_BMS_FAULT] != 0.0:
        return 0.0, 0.0
    soc = u[U_SOC]
    charge_w = u[U_MAX_CHARGE_POWER] * 1e3
    if not (math.isfinite(soc) and math.isfinite(charge_w)):
        return 0.0, 0.0
    f = soc_factor(soc, params)
    power = max(min(params.regen_power_max_w, charge_w), 0.0) * f
    torque = params.regen_torque_max_nm * f if power > 0.0 else 0.0
    return torque, power


def regen_allowance(inputs: VcuInputs, params: VcuParams) -> tuple[float, float]:
    """(torque N m, power W) the VCU grants; (0, 0) without a valid, fault-free BMS frame
    (`allowance` on the inputs' row)."""
    return allowance(inputs_row(inputs), params)


def speed_known_below(u: Any, params: VcuParams) -> bool:
    """True only when a valid frame of the inputs row ``u`` says the bus is (nearly) at rest
    (a frame without the signal read: NaN, not at rest)."""
    if u[U_BCU_STATUS] == E2E_OK and u[U_BCU_NONE] == 0.0:
        return u[U_VEHICLE_REF_SPEED] / _KMH < params.standstill_speed_mps
    if u[U_MCU_STATUS] == E2E_OK and u[U_MCU_NONE] == 0.0:
        w = abs(u[U_MOTOR_SPEED]) * _RAD_S_PER_RPM
        return w < params.standstill_motor_speed_rad_s
    return False


def _round_half_even(v: float) -> float:
    """The integer nearest to ``v`` (a float), ties to even (Python's ``round(v)``, as a
    float; -0.0 stays -0.0)."""
    f = math.floor(v)
    d = v - f  # exact
    if d > 0.5 or (d == 0.5 and f % 2.0 != 0.0):
        return f + 1.0
    return f


def round_tenth(v: float) -> float:
    """``round(v, 1)``, bit for bit: the tenth nearest to the exact value of ``v`` (ties to
    even), as the float nearest to it. 10 v is taken exactly, as ``s + e`` (8 v and 2 v are
    exact; their sum and its rounding error, Knuth's TwoSum), so that a product rounded onto a
    tie does not decide it; then ``n / 10`` is the float nearest to the tenth n/10. For
    ``|v| < 2**49`` (pedal travel in %)."""
    a, b = 8.0 * v, 2.0 * v
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    n = _round_half_even(s)
    if s - n == 0.5 and e > 0.0:
        n += 1.0
    elif s - n == -0.5 and e < 0.0:
        n -= 1.0
    r = n / 10.0
    return r if r != 0.0 else math.copysign(0.0, v)


# --- the kernel: one VCU cycle on the rows ----------------------------------------------------


def vcu_cycle(x: Any, u: Any, pk: Any, y: Any, out: Any) -> int:
    """One VCU cycle: state row ``x`` (`VcuState`) and inputs row ``u`` (`VcuInputRow`) to the
    new state row ``y`` and the outputs row ``out`` (`VcuOutputRow`); ``pk`` holds the
    parameters' view at 0."""
    p = pk[0]
    for i in range(STATE_SIZE):
        y[i] = x[i]
    pedal = x[VS_PEDAL]
    reading = u[U_PEDAL]
    if math.isfinite(reading) and 0.0 <= reading <= 1.0:
        pedal = reading
    else:
        y[VS_REJECTED] = x[VS_REJECTED] + 1.0
    decel = pedal_to_decel(pedal, p)
    if speed_known_below(u, p):
        mode = MODE_STANDSTILL
    elif pedal > p.pedal_deadband:
        mode = MODE_BRAKE
    else:
        mode = MODE_DRIVE
    torque, power = allowance(u, p)
    torque_sig = saturate(torque, SIG_REGEN_TORQUE, True)
    power_sig = saturate(power / 1e3, SIG_REGEN_POWER, True)
    out[O_VEHICLE_MODE] = float(mode)
    out[O_PEDAL_TRAVEL] = round_tenth(pedal * 100.0)
    out[O_DEMAND_DECEL] = saturate(decel, SIG_DEMAND_DECEL, True)
    out[O_REGEN_ENABLE] = 1.0 if torque_sig > 0.0 and power_sig > 0.0 else 0.0
    out[O_REGEN_TORQUE_ALLOWANCE] = torque_sig
    out[O_REGEN_POWER_ALLOWANCE] = power_sig
    out[O_MODE] = float(mode)
    out[O_DEMAND_DECEL_MPS2] = decel
    out[O_REGEN_TORQUE] = torque
    out[O_REGEN_POWER] = power
    y[VS_PEDAL] = pedal
    y[VS_CYCLES] = x[VS_CYCLES] + 1.0
    return 0


def step(state: VcuState, inputs: VcuInputs, params: VcuParams) -> tuple[VcuState, VcuOutputs]:
    """One VCU cycle on the records (`vcu_cycle` on their rows, interpreted)."""
    y, out = [0.0] * STATE_SIZE, [0.0] * OUTPUT_SIZE
    vcu_cycle(rows.to_row(state), inputs_row(inputs), params_view(params, False), y, out)
    return rows.from_row(VcuState, y), outputs_of(out)


KERNEL = kernels.Kernel(
    vcu_cycle,
    (sys.modules[__name__], frame_rows),
    "the VCU's step",
    # measured on the 2-core machine: compiling 1.0-1.4 s; loading from the cache 0.01 s after
    # another kernel (the plant's), 0.35 s as a process's first
    compile_s=1.5,
    hashed=(rows, _params_module, _can, _e2e, frame_rows.DBC_SOURCE),
)


def prepare(p: VcuParams | None = None) -> None:
    """Load the compiled step now if kernels run compiled and it is not loaded yet, so that a
    VCU's first cycle does not wait for it; ``p``: the VCU's parameters (None: the shipped)."""
    KERNEL.prepare(warm, p)


def warm(p: VcuParams | None = None) -> float:
    """Compile the step, or load it from numba's cache, now (scripts/test.sh runs this), with
    parameters ``p`` (None: the shipped ones); returns the seconds it took."""
    from ebus_vcu.params import default_params_path, load_vcu_params

    t0 = time.perf_counter()
    p = load_vcu_params(default_params_path()) if p is None else p
    u = np.array(inputs_row(VcuInputs(0.0, None, E2EStatus.NO_DATA)))
    x = np.array(rows.to_row(initial_state(p)))
    KERNEL.call(x, u, params_view(p, True), np.empty(STATE_SIZE), np.empty(OUTPUT_SIZE))
    return time.perf_counter() - t0
