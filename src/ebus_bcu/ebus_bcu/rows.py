"""The BCU's records as flat float rows: the layouts the compiled step reads and writes.

The BCU step is written once, in numba's subset of Python (ebus_msgs_py.kernels), over flat
float rows: no record crosses into compiled code. This leaf module generates every row's layout
from its record's field list (records.py), so that state keeps its names: a field's place in a
row is ``<PREFIX>_<FIELD>`` below (an offset relative to the record's own row), never a literal
index; a record nested in another sits at its own offset (``BS_SUPERVISOR`` in a `BcuState` row)
and a stage reads it at ``at + SV_FALLBACK``.

How each kind of field is laid out (one float each unless said):

- ``bool`` 1.0 / 0.0; ``int`` its value; ``str`` (a strategy) its DBC code (strategy_names);
- ``F4``, ``B4``, ``I4``: four values, wheel order fl, fr, rl, rr;
- ``tuple[float | None, ...]``, ``tuple[int | None, ...]`` (a `Command`'s wheels): four
  values, NaN for None (`NONE`; test with ``v != v``);
- ``F4 | None``: a flag (1.0: set) then four values;
- ``tuple[int, ...]`` (a valve's commands sent, newest first): its length, then
  `HISTORY_CAPACITY` slots; ``tuple[tuple[int, ...], ...]``: four of those;
- a nested record (``EstimatorState``, ``tuple[ValveState, ...]``: four of them) its own row.

`to_row` and `from_row` convert a record and its row both ways (the record wrappers of the stages
and the tests use them; a converted record equals the original). A record whose field kind is
not known here fails at import, naming the field.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import inspect
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ebus_bcu import records as R
from ebus_bcu.strategy_names import STRATEGIES

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams

NONE = math.nan  # a None wheel of a Command
#: slots of a command history (`ValveState.sent`, `WarningState.sent`): at least the commands
#: in transit plus one for the shortest cycle and the longest latency BcuParams allows
#: (ceil(0.05 s / 0.001 s) + 1 = 51; tests/unit/test_bcu_rows.py checks it)
HISTORY_CAPACITY = 64
HISTORY_SIZE = 1 + HISTORY_CAPACITY

_N = R.N_WHEELS
#: records nested in others, by their annotation's name
_RECORDS: dict[str, type] = {
    c.__name__: c
    for c in (
        R.SensorHealth,
        R.EstimatorState,
        R.SupervisorState,
        R.ControlMemory,
        R.ValveState,
        R.WarningState,
    )
}
_SCALARS = ("bool", "int", "float", "str")
_FOURS = {"F4": "float", "B4": "bool", "I4": "int"}
_OPTIONAL_FOURS = {"tuple[float | None, ...]": "float", "tuple[int | None, ...]": "int"}


@dataclasses.dataclass(frozen=True)
class Field:
    """One field of a row: its name, kind (module docstring), offset, width, element type
    (``bool``/``int``/``float``/``str``, or the nested record's class)."""

    name: str
    kind: str
    at: int
    width: int
    elem: Any


@dataclasses.dataclass(frozen=True)
class Layout:
    """A record's row: its fields in order and its size."""

    cls: type
    fields: tuple[Field, ...]
    size: int

    def at(self, name: str) -> int:
        """Offset of field ``name`` in the row (KeyError naming the record otherwise)."""
        for f in self.fields:
            if f.name == name:
                return f.at
        raise KeyError(f"{self.cls.__name__} has no field {name!r}")


_LAYOUTS: dict[type, Layout] = {}


def layout(cls: type) -> Layout:
    """The row layout of record class ``cls`` (a dataclass; built once)."""
    done = _LAYOUTS.get(cls)
    if done is not None:
        return done
    out, at = [], 0
    for f in dataclasses.fields(cls):
        kind, width, elem = _kind(cls, f)
        out.append(Field(f.name, kind, at, width, elem))
        at += width
    done = Layout(cls, tuple(out), at)
    _LAYOUTS[cls] = done
    return done


def _kind(cls: type, f: dataclasses.Field) -> tuple[str, int, Any]:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    if t in _SCALARS:
        return "scalar", 1, t
    if t in _FOURS:
        return "four", _N, _FOURS[t]
    if t in _OPTIONAL_FOURS:
        return "optional_four", _N, _OPTIONAL_FOURS[t]
    if t == "F4 | None":
        return "maybe_four", 1 + _N, "float"
    if t == "tuple[int, ...]":
        return "history", HISTORY_SIZE, "int"
    if t == "tuple[tuple[int, ...], ...]":
        return "histories", _N * HISTORY_SIZE, "int"
    if t in _RECORDS:
        return "record", layout(_RECORDS[t]).size, _RECORDS[t]
    if t.startswith("tuple[") and t.endswith(", ...]") and t[6:-6] in _RECORDS:
        sub = _RECORDS[t[6:-6]]
        return "records", _N * layout(sub).size, sub
    raise TypeError(f"rows: {cls.__name__}.{f.name}: no row layout for a field of type {t!r}")


# --- records -> rows ------------------------------------------------------------------------


def to_row(record: Any) -> list[float]:
    """``record`` as its row (a list of floats; see the module docstring)."""
    row = [0.0] * layout(type(record)).size
    put(row, 0, record)
    return row


def put(row: list[float], at: int, record: Any) -> None:
    """Write ``record``'s row into ``row`` at offset ``at``."""
    for f in layout(type(record)).fields:
        v, i = getattr(record, f.name), at + f.at
        if f.kind == "scalar":
            row[i] = float(STRATEGIES.index(v)) if f.elem == "str" else float(v)
        elif f.kind == "four":
            row[i : i + _N] = [float(e) for e in v]
        elif f.kind == "optional_four":
            row[i : i + _N] = [NONE if e is None else float(e) for e in v]
        elif f.kind == "maybe_four":
            row[i] = 0.0 if v is None else 1.0
            row[i + 1 : i + 1 + _N] = [0.0] * _N if v is None else [float(e) for e in v]
        elif f.kind == "history":
            _put_history(row, i, v)
        elif f.kind == "histories":
            for k in range(_N):
                _put_history(row, i + k * HISTORY_SIZE, v[k])
        elif f.kind == "record":
            put(row, i, v)
        else:  # records
            size = layout(f.elem).size
            for k in range(_N):
                put(row, i + k * size, v[k])


def _put_history(row: list[float], at: int, values: Sequence[int]) -> None:
    if len(values) > HISTORY_CAPACITY:
        raise ValueError(f"rows: a history of {len(values)} > {HISTORY_CAPACITY} commands")
    row[at] = float(len(values))
    row[at + 1 : at + 1 + len(values)] = [float(e) for e in values]
    row[at + 1 + len(values) : at + HISTORY_SIZE] = [0.0] * (HISTORY_CAPACITY - len(values))


# --- rows -> records ------------------------------------------------------------------------


def _scalar(v: float, elem: str) -> Any:
    if elem == "bool":
        return bool(v)
    if elem == "int":
        return int(v)
    if elem == "str":
        return STRATEGIES[int(v)]
    return float(v)


def _history(row: Sequence[float], at: int) -> tuple[int, ...]:
    n = int(row[at])
    return tuple(int(e) for e in row[at + 1 : at + 1 + n])


def from_row(cls: type, row: Sequence[float], at: int = 0) -> Any:
    """The record of class ``cls`` whose row is at offset ``at`` of ``row``."""
    values = {}
    for f in layout(cls).fields:
        i = at + f.at
        if f.kind == "scalar":
            values[f.name] = _scalar(row[i], f.elem)
        elif f.kind == "four":
            values[f.name] = tuple(_scalar(row[i + k], f.elem) for k in range(_N))
        elif f.kind == "optional_four":
            values[f.name] = tuple(
                None if row[i + k] != row[i + k] else _scalar(row[i + k], f.elem) for k in range(_N)
            )
        elif f.kind == "maybe_four":
            values[f.name] = tuple(float(row[i + 1 + k]) for k in range(_N)) if row[i] else None
        elif f.kind == "history":
            values[f.name] = _history(row, i)
        elif f.kind == "histories":
            values[f.name] = tuple(_history(row, i + k * HISTORY_SIZE) for k in range(_N))
        elif f.kind == "record":
            values[f.name] = from_row(f.elem, row, i)
        else:  # records
            size = layout(f.elem).size
            values[f.name] = tuple(from_row(f.elem, row, i + k * size) for k in range(_N))
    return cls(**values)


# --- the offsets the step's code reads (relative to each record's row) -----------------------

INPUTS = layout(R.BcuInputs)
U_T = INPUTS.at("t_s")
U_OMEGA = INPUTS.at("wheel_speed_rad_s")
U_CHAMBER = INPUTS.at("chamber_pressure_pa")
U_SUPPLY = INPUTS.at("foot_valve_pressure_pa")
U_AX = INPUTS.at("accel_x_mps2")
U_YAW = INPUTS.at("yaw_rate_rad_s")
U_PEDAL = INPUTS.at("pedal_travel")
U_DEMAND_DECEL = INPUTS.at("demand_decel_mps2")
U_VEHICLE_MODE = INPUTS.at("vehicle_mode")
U_VCU_DEMAND_VALID = INPUTS.at("vcu_demand_valid")
U_REGEN_ALLOWANCE = INPUTS.at("regen_allowance_nm")
U_REGEN_ENABLE = INPUTS.at("regen_enable")
U_REGEN_ALLOWANCE_VALID = INPUTS.at("regen_allowance_valid")
U_MOTOR = INPUTS.at("mcu_actual_torque_nm")
U_MOTOR_SPEED = INPUTS.at("mcu_motor_speed_rad_s")
U_AVAIL_REGEN = INPUTS.at("mcu_avail_regen_nm")
U_AVAIL_DRIVE = INPUTS.at("mcu_avail_drive_nm")
U_FAULT_FLAGS = INPUTS.at("mcu_fault_flags")
U_MCU_VALID = INPUTS.at("mcu_valid")
INPUT_SIZE = INPUTS.size

ESTIMATE = layout(R.Estimate)  # the estimate stage's output (stages/estimate.py writes it)
E_V_REF = ESTIMATE.at("v_ref_mps")
E_AX = ESTIMATE.at("accel_x_mps2")
E_MASS = ESTIMATE.at("mass_kg")
E_EXCLUDED = ESTIMATE.at("excluded")
E_AXLE_DEAD = ESTIMATE.at("axle_dead")
E_SLIP = ESTIMATE.at("slip")
E_WHEEL_ACCEL = ESTIMATE.at("wheel_accel_mps2")
E_T_STEADY = ESTIMATE.at("t_steady_nm")
E_T_DYNA = ESTIMATE.at("t_dyna_nm")
E_DEMAND = ESTIMATE.at("demand_nm")
E_PNEUMATIC = ESTIMATE.at("pneumatic_nm")
E_SUPPLY = ESTIMATE.at("foot_valve_pressure_pa")
E_BRAKING = ESTIMATE.at("braking")
E_ABS_ALLOWED = ESTIMATE.at("abs_allowed")
E_EXCLUDED_S = ESTIMATE.at("excluded_s")
ESTIMATE_SIZE = ESTIMATE.size

SUPERVISION = layout(R.Supervision)
SUP_FAULT_MCU = SUPERVISION.at("fault_mcu")
SUP_FAULT_VCU = SUPERVISION.at("fault_vcu")
SUP_FALLBACK = SUPERVISION.at("fallback")
SUP_STRATEGY = SUPERVISION.at("strategy")
SUP_SHAFT_MIN = SUPERVISION.at("shaft_min_nm")
SUP_SHAFT_MAX = SUPERVISION.at("shaft_max_nm")
SUPERVISION_SIZE = SUPERVISION.size

COMMAND = layout(R.Command)
CMD_TORQUE_TARGET = COMMAND.at("torque_target_nm")
CMD_VALVE_OVERRIDE = COMMAND.at("valve_override")
CMD_MOTOR_REQUEST = COMMAND.at("motor_request_nm")
CMD_REQUEST_MODE = COMMAND.at("request_mode")
COMMAND_SIZE = COMMAND.size

OUTPUTS = layout(R.BcuOutputs)
O_VALVE_CMD = OUTPUTS.at("valve_cmd")
O_MOTOR_REQUEST = OUTPUTS.at("motor_torque_request_nm")
O_REQUEST_MODE = OUTPUTS.at("request_mode")
O_ABS_ACTIVE = OUTPUTS.at("abs_active")
O_FALLBACK = OUTPUTS.at("fallback_active")
O_FAULT_MCU = OUTPUTS.at("fault_mcu")
O_FAULT_VCU = OUTPUTS.at("fault_vcu")
O_SENSOR_MASK = OUTPUTS.at("fault_sensor_mask")
O_STRATEGY = OUTPUTS.at("strategy")
O_V_REF = OUTPUTS.at("v_ref_mps")
O_MASS = OUTPUTS.at("mass_estimate_kg")
O_SLIP = OUTPUTS.at("slip")
O_WHEEL_ACCEL = OUTPUTS.at("wheel_accel_mps2")
O_T_STEADY = OUTPUTS.at("t_steady_nm")
O_T_DYNA = OUTPUTS.at("t_dyna_nm")
O_PRESSURE_TARGET = OUTPUTS.at("pressure_target_pa")
O_LAMP = OUTPUTS.at("abs_warning_lamp")
O_MODULATOR_MASK = OUTPUTS.at("fault_modulator_mask")
OUTPUT_SIZE = OUTPUTS.size

CONTROL = layout(R.ControlMemory)
CM_ABS_ACTIVE = CONTROL.at("abs_active")
CM_ABS_EXIT = CONTROL.at("abs_exit_s")
CM_RB_PHASE = CONTROL.at("rb_phase")
CM_RB_TIMER = CONTROL.at("rb_timer_s")
CM_T_STEADY_FILT = CONTROL.at("t_steady_filt_nm")
CM_DYNA_BIAS = CONTROL.at("dyna_bias_nm")
CM_MOTOR_REQUEST = CONTROL.at("motor_request_nm")
CM_REGEN_INHIBIT = CONTROL.at("regen_inhibit")
CM_PID_INTEGRAL = CONTROL.at("pid_integral")
CM_PID_PREV_ERROR = CONTROL.at("pid_prev_error")
CM_GMA = CONTROL.at("gma_s")
CM_REGEN_ONLY_ENTRY = CONTROL.at("regen_only_entry_wheel_nm")
CM_PARTNER_TORQUE = CONTROL.at("partner_torque_nm")
CM_UNSEEN_ERROR = CONTROL.at("unseen_error_pa_s")
CONTROL_SIZE = CONTROL.size

SUPERVISOR = layout(R.SupervisorState)
SV_FALLBACK = SUPERVISOR.at("fallback")
SV_MCU_OK = SUPERVISOR.at("mcu_ok_s")
SV_LINKS_SEEN = SUPERVISOR.at("links_seen")
SV_ENTRIES = SUPERVISOR.at("entries")
SUPERVISOR_SIZE = SUPERVISOR.size

VALVE = layout(R.ValveState)
VS_CMD = VALVE.at("cmd")
VS_HELD = VALVE.at("held_s")
VS_SENT = VALVE.at("sent")  # its length; the commands at VS_SENT + 1 + k, newest first
VALVE_SIZE = VALVE.size

WARNING = layout(R.WarningState)
WS_SENSORS_OK = WARNING.at("sensors_ok_s")
WS_CYCLE_STEP = WARNING.at("cycle_step")
WS_CYCLE_STEP_S = WARNING.at("cycle_step_s")
WS_CHECKED = WARNING.at("checked")
WS_LATCHED = WARNING.at("latched")
WS_MISMATCH = WARNING.at("mismatch_s")
WS_MODULATOR_FAULT = WARNING.at("modulator_fault")
WS_PRESSURE_PREV = WARNING.at("pressure_prev_pa")  # the flag; the pressures at + 1 + i
WS_SUPPLY_PREV = WARNING.at("supply_prev_pa")
WS_SENT = WARNING.at("sent")  # wheel i's history at WS_SENT + i * HISTORY_SIZE
WARNING_SIZE = WARNING.size

STATE = layout(R.BcuState)
BS_ESTIMATOR = STATE.at("estimator")  # 0: the estimate stage's S_* offsets are the row's
BS_SUPERVISOR = STATE.at("supervisor")
BS_CONTROL = STATE.at("control")
BS_VALVES = STATE.at("valves")  # wheel i's ValveState at BS_VALVES + i * VALVE_SIZE
BS_WARNING = STATE.at("warning")
BS_CYCLES = STATE.at("cycles")
STATE_SIZE = STATE.size


# --- the parameters' view: BcuParams' numbers, flags and wheel tuples, built once -----------

_VIEW_TYPES: dict[str, Any] = {
    "float": np.float64,
    "int": np.int64,
    "bool": np.bool_,
    "tuple[float, float, float, float]": (np.float64, (_N,)),
}


def _type_name(t: Any) -> str:
    return t if isinstance(t, str) else getattr(t, "__name__", str(t))


@functools.cache
def _view_fields() -> tuple[tuple[str, Any], ...]:
    """(name, numpy type) of every `BcuParams` field and property the view holds: those of the
    kinds in `_VIEW_TYPES` (a string, such as ``strategy``, is no kernel's). Built on first use:
    importing this module does not import the parameter loader (the strategy registry imports
    it, and must not: tests/unit/test_bcu_strategy_registry.py)."""
    from ebus_bcu.params import BcuParams

    out = []
    for f in dataclasses.fields(BcuParams):
        t = _type_name(f.type)
        if t in _VIEW_TYPES:
            out.append((f.name, _VIEW_TYPES[t]))
    for name, prop in inspect.getmembers(BcuParams, lambda v: isinstance(v, property)):
        t = _type_name(prop.fget.__annotations__.get("return", ""))
        if t in _VIEW_TYPES:
            out.append((name, _VIEW_TYPES[t]))
    return tuple(out)


@functools.cache
def _view_types() -> tuple[Any, Any]:
    """(the interpreted view's NamedTuple class, the compiled view's numpy dtype)."""
    fields = _view_fields()
    return collections.namedtuple("BcuParamsView", [n for n, _ in fields]), np.dtype(list(fields))


_VIEWS: tuple[Any, Any, Any] = (None, None, None)  # (params, interpreted view, compiled view)


def params_view(p: BcuParams, compiled: bool) -> Any:
    """The kernel's ``pk`` for parameters ``p``: a one-element record array (compiled) or a
    one-element tuple of a ``BcuParamsView`` (interpreted), the same fields and values; built once
    per parameter set."""
    views = _VIEWS
    if views[0] is not p:
        view_cls, dtype = _view_types()
        values = [getattr(p, n) for n, _ in _view_fields()]
        rec = np.zeros(1, dtype=dtype)
        rec[0] = tuple(values)
        views = (p, (view_cls(*values),), rec)
        _set_views(views)
    return views[2] if compiled else views[1]


def _set_views(views: tuple[Any, Any, Any]) -> None:
    global _VIEWS
    _VIEWS = views
