"""Motor control unit: a CAN torque request in, a shaft torque command within limits out.

Pure Python (no rclpy): the MCU node and the batch engine call the same step, once per bus
cycle. Each cycle, in order (the full rules: docs/MODELS.md, "The MCU"):

1. Request check: the request counts only when the CanReceiver says the frame is E2E OK and
   every value lies in its DBC range; an out-of-range value is rejected and counted
   (``McuState.rejected_requests``), never clipped into range.
2. Motor envelope at the current speed (torque below base speed, power above), regen faded to
   zero towards standstill and when rolling backwards.
3. Battery: the BMS_Status charge/discharge power limits; without a valid BMS frame, or with
   BmsFault, no torque at all.
4. Torque rate limit while the request is valid; a lost or invalid request ramps the command to
   zero (`zero_torque_deadline_s` bounds when it is zero).

The cycle is `mcu_cycle`: a kernel (ebus_msgs_py.kernels) written once in numba's subset of
Python over flat float rows (the `McuState` row, the `McuInputRow` and `McuOutputRow` rows of
this module), run compiled, or interpreted on lists with the same results bit for bit
(``EBUS_COMPILED=0``, or without numba). The MCU's application (app.py) runs it on its rows once
a cycle; ``step(state, inputs, params) -> (state, outputs)`` runs it on the records (tests,
tools). The DBC ranges it checks and saturates to are constants read from the CAN matrix at
import (a compiled kernel freezes them; the DBC file is in its cache key).

Sign convention (docs/INTERFACES.md): shaft torque positive drives, negative brakes (regen);
motor speed positive when the bus rolls forward; with efficiency ``eta`` the battery sees
``T * omega / eta`` motoring and ``T * omega * eta`` generating. FaultFlags: the DBC comment of
MCU_Status.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, make_dataclass
from typing import Any

import numpy as np

from ebus_mcu import params as _params_module
from ebus_mcu.params import McuParams
from ebus_msgs_py import can as _can
from ebus_msgs_py import e2e as _e2e
from ebus_msgs_py import frame_rows, kernels, rows
from ebus_msgs_py.can import matrix
from ebus_msgs_py.e2e import E2EParams, E2EStatus
from ebus_msgs_py.frame_rows import (
    E2E_NO_DATA,
    E2E_OK,
    E2E_TIMEOUT,
    E2E_VALID,
    frame_fields,
    put_frame,
    saturate,
    signal_bounds,
)
from ebus_msgs_py.rows import params_view

REQUEST_FRAME = "BCU_MotorTorqueRequest"
STATUS_FRAME = "MCU_Status"
BMS_FRAME = "BMS_Status"

FAULT_REQUEST_TIMEOUT = 1 << 0
FAULT_REQUEST_E2E = 1 << 1
FAULT_REQUEST_RANGE = 1 << 2
FAULT_BMS = 1 << 3

#: Signals whose DBC value table is narrower than their bit field (code -> must be defined).
_ENUM_SIGNALS = ("RequestMode", "Strategy", "AbsActive")
_RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True)
class McuState:
    """What the MCU remembers between cycles."""

    torque_cmd_nm: float = 0.0  # last shaft torque command (positive drives)
    last_request_counter: int | None = None  # AliveCounter of the last request seen
    rejected_requests: int = 0  # fresh frames refused for an out-of-range value
    invalid_cycles: int = 0  # cycles without a usable request (timeout, E2E, range)
    cycles: int = 0


@dataclass(frozen=True)
class McuInputs:
    """One cycle's inputs.

    ``request`` / ``bms``: the last E2E-checked values of BCU_MotorTorqueRequest / BMS_Status
    (``RxFrame.values``, physical units of the DBC) and their receiver verdicts. Values are used
    only when the status is OK. ``motor_speed_rad_s`` / ``motor_torque_nm``: /io/motor velocity
    and effort (resolver speed, phase-current torque estimate).
    """

    request: Mapping[str, float] | None
    request_status: E2EStatus
    motor_speed_rad_s: float
    motor_torque_nm: float
    bms: Mapping[str, float] | None
    bms_status: E2EStatus

    @classmethod
    def from_rx(
        cls, request_rx: Any, bms_rx: Any, motor_speed_rad_s: float, motor_torque_nm: float
    ):
        """From two CanReceiver RxFrame objects (``.values``, ``.status``)."""
        return cls(
            request_rx.values,
            request_rx.status,
            motor_speed_rad_s,
            motor_torque_nm,
            bms_rx.values,
            bms_rx.status,
        )


@dataclass(frozen=True)
class McuOutputs:
    torque_cmd_nm: float  # shaft torque command to the plant (/io/motor_torque_cmd)
    status: dict[str, float]  # MCU_Status application signals (CRC/AliveCounter by the sender)
    fault_flags: int
    drive_limit_nm: float  # largest positive torque allowed now (>= 0)
    regen_limit_nm: float  # largest regen torque magnitude allowed now (>= 0)
    request_valid: bool


# --- the rows ---------------------------------------------------------------------------------


#: the request's signals the step reads (all but the CRC); those of BMS_Status it reads
REQUEST_SIGNALS = tuple(n for n in matrix().frame(REQUEST_FRAME).signals if n != "CRC")
BMS_SIGNALS = ("BmsFault", "MaxChargePower", "MaxDischargePower")
#: the MCU_Status application signals (the sender adds CRC and AliveCounter)
STATUS_SIGNALS = (
    "FaultFlags",
    "ActualTorque",
    "MotorSpeed",
    "AvailRegenTorque",
    "AvailDriveTorque",
)


#: The inputs row: what `McuInputs` carries.
McuInputRow = make_dataclass(
    "McuInputRow",
    [
        *frame_fields("request", REQUEST_SIGNALS),
        *frame_fields("bms", BMS_SIGNALS),
        ("motor_speed_rad_s", "float"),
        ("motor_torque_nm", "float"),
    ],
    frozen=True,
    namespace={"__module__": __name__},
)
#: The outputs row: what `McuOutputs` carries, the status signals by name.
McuOutputRow = make_dataclass(
    "McuOutputRow",
    [
        ("torque_cmd_nm", "float"),
        *((f"status_{name}", "float") for name in STATUS_SIGNALS),
        ("fault_flags", "int"),
        ("drive_limit_nm", "float"),
        ("regen_limit_nm", "float"),
        ("request_valid", "bool"),
    ],
    frozen=True,
    namespace={"__module__": __name__},
)

_S, _U, _O = rows.layout(McuState), rows.layout(McuInputRow), rows.layout(McuOutputRow)
STATE_SIZE, INPUT_SIZE, OUTPUT_SIZE = _S.size, _U.size, _O.size
MS_TORQUE = _S.at("torque_cmd_nm")
MS_COUNTER = _S.at("last_request_counter")
MS_REJECTED = _S.at("rejected_requests")
MS_INVALID = _S.at("invalid_cycles")
MS_CYCLES = _S.at("cycles")
U_REQUEST_NONE = _U.at("request_none")
U_REQUEST_STATUS = _U.at("request_status")
U_ALIVE_COUNTER = _U.at("request_AliveCounter")
U_REQUEST_MODE = _U.at("request_RequestMode")
U_TORQUE_REQUEST = _U.at("request_TorqueRequest")
U_BMS_NONE = _U.at("bms_none")
U_BMS_STATUS = _U.at("bms_status")
U_BMS_FAULT = _U.at("bms_BmsFault")
U_MAX_CHARGE_POWER = _U.at("bms_MaxChargePower")
U_MAX_DISCHARGE_POWER = _U.at("bms_MaxDischargePower")
U_MOTOR_SPEED = _U.at("motor_speed_rad_s")
U_MOTOR_TORQUE = _U.at("motor_torque_nm")
O_TORQUE = _O.at("torque_cmd_nm")
O_FAULT_FLAGS_SIGNAL = _O.at("status_FaultFlags")
O_ACTUAL_TORQUE = _O.at("status_ActualTorque")
O_MOTOR_SPEED = _O.at("status_MotorSpeed")
O_AVAIL_REGEN = _O.at("status_AvailRegenTorque")
O_AVAIL_DRIVE = _O.at("status_AvailDriveTorque")
O_FAULT_FLAGS = _O.at("fault_flags")
O_DRIVE_LIMIT = _O.at("drive_limit_nm")
O_REGEN_LIMIT = _O.at("regen_limit_nm")
O_REQUEST_VALID = _O.at("request_valid")
#: (name, offset) of every status signal in the outputs row, of every signal in the inputs row
STATUS_AT = tuple((name, _O.at(f"status_{name}")) for name in STATUS_SIGNALS)
REQUEST_AT = tuple((name, _U.at(f"request_{name}")) for name in REQUEST_SIGNALS)
BMS_AT = tuple((name, _U.at(f"bms_{name}")) for name in BMS_SIGNALS)

#: the request check: offset, DBC minimum and maximum, integer-coded, of every signal it checks
_CHECKED = tuple(n for n in REQUEST_SIGNALS if n != "AliveCounter")
_REQUEST_SPEC = matrix().frame(REQUEST_FRAME).signals
RANGE_AT = tuple(_U.at(f"request_{n}") for n in _CHECKED)
RANGE_MIN = tuple(float(_REQUEST_SPEC[n].minimum) for n in _CHECKED)
RANGE_MAX = tuple(float(_REQUEST_SPEC[n].maximum) for n in _CHECKED)
RANGE_ENUM = tuple(n in _ENUM_SIGNALS for n in _CHECKED)


SAT_ACTUAL_TORQUE = signal_bounds(STATUS_FRAME, "ActualTorque")
SAT_MOTOR_SPEED = signal_bounds(STATUS_FRAME, "MotorSpeed")
SAT_AVAIL_REGEN = signal_bounds(STATUS_FRAME, "AvailRegenTorque")
SAT_AVAIL_DRIVE = signal_bounds(STATUS_FRAME, "AvailDriveTorque")


def put_inputs(
    u: Any,
    request: Any,
    request_status: E2EStatus,
    bms: Any,
    bms_status: E2EStatus,
    motor_speed_rad_s: float,
    motor_torque_nm: float,
) -> None:
    """The inputs row ``u`` (`McuInputRow`) of one cycle (`McuInputs`' fields); ValueError
    (naming the values) on a non-finite motor feedback."""
    speed, measured = float(motor_speed_rad_s), float(motor_torque_nm)
    if not (math.isfinite(speed) and math.isfinite(measured)):
        raise ValueError(f"mcu: non-finite motor feedback (speed {speed}, torque {measured})")
    put_frame(u, U_REQUEST_NONE, REQUEST_AT, request, request_status)
    put_frame(u, U_BMS_NONE, BMS_AT, bms, bms_status)
    u[U_MOTOR_SPEED] = speed
    u[U_MOTOR_TORQUE] = measured


def outputs_of(o: Any) -> McuOutputs:
    """The `McuOutputs` record of the outputs row ``o``."""
    return McuOutputs(
        torque_cmd_nm=float(o[O_TORQUE]),
        status={name: float(o[i]) for name, i in STATUS_AT},
        fault_flags=int(o[O_FAULT_FLAGS]),
        drive_limit_nm=float(o[O_DRIVE_LIMIT]),
        regen_limit_nm=float(o[O_REGEN_LIMIT]),
        request_valid=o[O_REQUEST_VALID] != 0.0,
    )


def initial_state(params: McuParams | None = None) -> McuState:
    return McuState()


# --- the laws (row code: ``params`` is an McuParams or its view) ------------------------------


def regen_fade(speed_rad_s: float, params: McuParams) -> float:
    """Fraction 0..1 of the regen envelope available at ``speed_rad_s`` (0 at and below zero)."""
    lo, hi = params.regen_fade_zero_rad_s, params.regen_fade_full_rad_s
    if speed_rad_s <= lo or speed_rad_s <= 0.0:
        return 0.0
    if speed_rad_s >= hi:
        return 1.0
    return (speed_rad_s - lo) / (hi - lo)


def envelope_nm(speed_rad_s: float, params: McuParams) -> float:
    """Motor torque magnitude limit at ``speed_rad_s``: T_max below base speed, P_max/|w| above."""
    w = abs(speed_rad_s)
    if w * params.max_torque_nm <= params.max_power_w:
        return params.max_torque_nm
    return params.max_power_w / w


def _power_torque(power_w: float, speed_rad_s: float, cap_nm: float) -> float:
    """Torque at which |T * w| equals ``power_w``, capped (no limit at standstill)."""
    if power_w <= 0.0:
        return 0.0
    w = abs(speed_rad_s)
    return cap_nm if w * cap_nm <= power_w else power_w / w


def torque_limits(
    speed_rad_s: float, charge_w: float, discharge_w: float, params: McuParams
) -> tuple[float, float]:
    """(drive limit, regen limit) as non-negative magnitudes: motor envelope and battery power.

    The command must lie in ``[-regen, +drive]``. ``charge_w``/``discharge_w`` are the battery's
    electrical power limits; converted to shaft power with the efficiency.
    """
    env = envelope_nm(speed_rad_s, params)
    eta = params.efficiency
    if speed_rad_s >= 0.0:  # positive torque is motoring
        drive = _power_torque(discharge_w * eta, speed_rad_s, env)
    else:  # positive torque brakes a backwards roll: generating
        drive = _power_torque(charge_w / eta, speed_rad_s, env)
    regen = _power_torque(charge_w / eta, speed_rad_s, env * regen_fade(speed_rad_s, params))
    return drive, regen


def zero_torque_deadline_s(params: McuParams, e2e: E2EParams | None = None) -> float:
    """Bound on the time from the last good request frame to a zero torque command.

    The receiver's state machine sees a silent or corrupt request stream INVALID
    `E2EParams.invalid_after_s` after the last good frame (the first cycle from then on), and
    the ramp from full torque takes ``max_torque_nm / fault_ramp_nm_per_s``.
    """
    e2e = params.e2e() if e2e is None else e2e
    spec = matrix().frame(REQUEST_FRAME)
    seen_cycles = math.ceil(e2e.invalid_after_s(spec.cycle_time_s) / params.cycle_s - 1e-9)
    ramp_cycles = math.ceil(params.max_torque_nm / (params.fault_ramp_nm_per_s * params.cycle_s))
    return params.cycle_s * (seen_cycles + ramp_cycles)


def signal_out_of_range(u: Any, k: int) -> bool:
    """Whether checked request signal ``k`` (`RANGE_AT`) of the inputs row ``u`` is missing
    (NaN), not finite, outside its DBC range or, integer-coded, not an integer."""
    v = u[RANGE_AT[k]]
    return (
        not math.isfinite(v)
        or not RANGE_MIN[k] <= v <= RANGE_MAX[k]
        or (RANGE_ENUM[k] and v != math.floor(v))
    )


def request_out_of_range(request: Mapping[str, float]) -> list[str]:
    """Signals of a decoded request outside the DBC range or value table (empty if fine)."""
    u = [0.0] * INPUT_SIZE
    put_frame(u, U_REQUEST_NONE, REQUEST_AT, request, E2EStatus.OK)
    return [name for k, name in enumerate(_CHECKED) if signal_out_of_range(u, k)]


def bms_limits(u: Any) -> tuple[bool, float, float]:
    """(usable, charge W, discharge W) of the inputs row ``u``'s BMS frame: usable when valid,
    fault-free and with finite, non-negative limits."""
    if u[U_BMS_STATUS] != E2E_OK or u[U_BMS_NONE] != 0.0 or u[U_BMS_FAULT] != 0.0:
        return False, 0.0, 0.0
    charge = u[U_MAX_CHARGE_POWER] * 1e3
    discharge = u[U_MAX_DISCHARGE_POWER] * 1e3
    if not (math.isfinite(charge) and math.isfinite(discharge)) or charge < 0 or discharge < 0:
        return False, 0.0, 0.0
    return True, charge, discharge


# --- the kernel: one MCU cycle on the rows ----------------------------------------------------


def mcu_cycle(x: Any, u: Any, pk: Any, y: Any, out: Any) -> int:
    """One MCU cycle: state row ``x`` (`McuState`) and inputs row ``u`` (`McuInputRow`) to the
    new state row ``y`` and the outputs row ``out`` (`McuOutputRow`); ``pk`` holds the
    parameters' view at 0. Check the request, limit it, slew it, report status."""
    p = pk[0]
    for i in range(STATE_SIZE):
        y[i] = x[i]
    speed, measured = u[U_MOTOR_SPEED], u[U_MOTOR_TORQUE]
    if not (math.isfinite(speed) and math.isfinite(measured)):
        raise ValueError("mcu: non-finite motor feedback")

    faults = 0
    usable, charge, discharge = bms_limits(u)
    drive_lim = regen_lim = 0.0
    if usable:
        drive_lim, regen_lim = torque_limits(speed, charge, discharge, p)
    else:
        faults |= FAULT_BMS

    rejected = x[MS_REJECTED]
    counter = x[MS_COUNTER]  # NaN: no request seen yet
    target, has_target = 0.0, False  # no usable request this cycle unless set
    status = u[U_REQUEST_STATUS]
    valid = False
    for code in E2E_VALID:
        valid = valid or status == code
    if status in (E2E_TIMEOUT, E2E_NO_DATA) or (valid and u[U_REQUEST_NONE] != 0.0):
        faults |= FAULT_REQUEST_TIMEOUT
    elif not valid:
        faults |= FAULT_REQUEST_E2E
    else:
        c = u[U_ALIVE_COUNTER]
        fresh_counter = float(int(c)) if c == c else -1.0
        fresh = fresh_counter != x[MS_COUNTER]
        counter = fresh_counter
        bad = False
        for k in range(len(RANGE_AT)):
            bad = bad or signal_out_of_range(u, k)
        if bad:
            faults |= FAULT_REQUEST_RANGE
            if fresh:
                rejected += 1.0
        elif int(u[U_REQUEST_MODE]) == 0:
            has_target = True
        else:
            target, has_target = u[U_TORQUE_REQUEST], True

    prev = x[MS_TORQUE]
    if not has_target:
        step_nm = p.fault_ramp_nm_per_s * p.cycle_s
        cmd = math.copysign(max(abs(prev) - step_nm, 0.0), prev)
    else:
        target = min(max(target, -regen_lim), drive_lim)
        step_nm = p.torque_rate_nm_per_s * p.cycle_s
        cmd = min(max(target, prev - step_nm), prev + step_nm)
    # The envelope can shrink faster than any ramp (BMS limit drop, speed): it always wins.
    cmd = min(max(cmd, -regen_lim), drive_lim)
    if cmd == 0.0:
        cmd = 0.0  # no negative zero on the wire

    out[O_TORQUE] = cmd
    out[O_FAULT_FLAGS_SIGNAL] = float(faults)
    out[O_ACTUAL_TORQUE] = float(round(saturate(measured, SAT_ACTUAL_TORQUE, False)))
    out[O_MOTOR_SPEED] = float(round(saturate(speed * _RPM_PER_RAD_S, SAT_MOTOR_SPEED, False)))
    out[O_AVAIL_REGEN] = saturate(regen_lim, SAT_AVAIL_REGEN, True)
    out[O_AVAIL_DRIVE] = saturate(drive_lim, SAT_AVAIL_DRIVE, True)
    out[O_FAULT_FLAGS] = float(faults)
    out[O_DRIVE_LIMIT] = drive_lim
    out[O_REGEN_LIMIT] = regen_lim
    out[O_REQUEST_VALID] = 1.0 if has_target else 0.0
    y[MS_TORQUE] = cmd
    y[MS_COUNTER] = counter
    y[MS_REJECTED] = rejected
    y[MS_INVALID] = x[MS_INVALID] + (0.0 if has_target else 1.0)
    y[MS_CYCLES] = x[MS_CYCLES] + 1.0
    return 0


def step(state: McuState, inputs: McuInputs, params: McuParams) -> tuple[McuState, McuOutputs]:
    """One MCU cycle on the records (`mcu_cycle` on their rows, interpreted)."""
    u = [0.0] * INPUT_SIZE
    put_inputs(
        u,
        inputs.request,
        inputs.request_status,
        inputs.bms,
        inputs.bms_status,
        inputs.motor_speed_rad_s,
        inputs.motor_torque_nm,
    )
    y, out = [0.0] * STATE_SIZE, [0.0] * OUTPUT_SIZE
    mcu_cycle(rows.to_row(state), u, params_view(params, False), y, out)
    return rows.from_row(McuState, y), outputs_of(out)


KERNEL = kernels.Kernel(
    mcu_cycle,
    (sys.modules[__name__], frame_rows),
    "the MCU's step",
    # measured on the 2-core machine: compiling 1.7-1.8 s; loading from the cache 0.01 s after
    # another kernel (the plant's), 0.35 s as a process's first
    compile_s=2.0,
    hashed=(rows, _params_module, _can, _e2e, frame_rows.DBC_SOURCE),
)


def prepare(p: McuParams | None = None) -> None:
    """Load the compiled step now if kernels run compiled and it is not loaded yet, so that an
    MCU's first cycle does not wait for it; ``p``: the MCU's parameters (None: the shipped)."""
    KERNEL.prepare(warm, p)


def warm(p: McuParams | None = None) -> float:
    """Compile the step, or load it from numba's cache, now (scripts/test.sh runs this), with
    parameters ``p`` (None: the shipped ones); returns the seconds it took."""
    from ebus_mcu.params import default_params_path, load_mcu_params

    t0 = time.perf_counter()
    p = load_mcu_params(default_params_path()) if p is None else p
    u = np.zeros(INPUT_SIZE)
    put_inputs(u, None, E2EStatus.NO_DATA, None, E2EStatus.NO_DATA, 0.0, 0.0)
    x = np.array(rows.to_row(initial_state(p)))
    KERNEL.call(x, u, params_view(p, True), np.empty(STATE_SIZE), np.empty(OUTPUT_SIZE))
    return time.perf_counter() - t0
