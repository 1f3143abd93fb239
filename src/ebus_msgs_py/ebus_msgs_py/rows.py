"""Records as flat float rows: the layouts compiled kernels read and write (ebus_msgs_py.kernels).

A kernel runs in numba's subset of Python over flat float rows: no record crosses into compiled
code. This module generates a row's layout from a record's field list (a frozen dataclass), so
that state keeps its names: a field's place in a row is an offset named after the field (the
packages' row modules, e.g. ebus_bcu/rows.py, give each one a constant), never a literal index;
a record nested in another sits at its own offset.

How each kind of field is laid out (one float each unless said):

- ``bool`` 1.0 / 0.0; ``int`` its value; ``str`` its index in the choices registered for the
  field's name (`string_field`); ``int | None`` its value, NaN for None;
- ``F4``, ``B4``, ``I4`` (the wheel tuples): four values, wheel order fl, fr, rl, rr;
- ``tuple[float | None, ...]``, ``tuple[int | None, ...]`` (one per wheel): four values, NaN for
  None (`NONE`; test with ``v != v``);
- ``F4 | None``: a flag (1.0: set) then four values;
- ``tuple[int, ...]`` (a command history, newest first): its length, then `HISTORY_CAPACITY`
  slots; ``tuple[tuple[int, ...], ...]``: four of those;
- a nested record (a dataclass named in the record's module) its own row; ``tuple[R, ...]`` four
  of them (one per wheel).

`to_row` and `from_row` convert a record and its row both ways (a converted record equals the
original: same values, same field types). A field whose kind is not known here fails when the
layout is built, naming the field. `params_view` is a parameter set as a kernel reads it.
"""

from __future__ import annotations

import collections
import dataclasses
import inspect
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from ebus_msgs_py import kernels

N_WHEELS = 4

NONE = math.nan  # a None wheel (e.g. of the BCU's Command)
#: slots of a command history (`ValveState.sent`, `WarningState.sent`): at least the commands
#: in transit plus one for the shortest cycle and the longest latency BcuParams allows
#: (ceil(0.05 s / 0.001 s) + 1 = 51; tests/unit/test_bcu_rows.py checks it)
HISTORY_CAPACITY = 64
HISTORY_SIZE = 1 + HISTORY_CAPACITY

_N = N_WHEELS
_CHOICES: dict[str, tuple[str, ...]] = {}  # a str field's name -> its values, by row value


def string_field(name: str, choices: Sequence[str]) -> None:
    """Lay out every ``str`` field called ``name`` as its index in ``choices``."""
    _CHOICES[name] = tuple(choices)


def _nested(cls: type, name: str) -> type | None:
    """The dataclass called ``name`` in record ``cls``'s module, if any."""
    found = getattr(sys.modules[cls.__module__], name, None)
    return found if dataclasses.is_dataclass(found) else None


_SCALARS = ("bool", "int", "float")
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
    if t == "str":
        if f.name not in _CHOICES:
            raise TypeError(f"rows: {cls.__name__}.{f.name}: a str field needs string_field()")
        return "scalar", 1, f.name
    if t in _SCALARS:
        return "scalar", 1, t
    if t == "int | None":
        return "optional_int", 1, "int"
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
    sub = _nested(cls, t)
    if sub is not None:
        return "record", layout(sub).size, sub
    sub = _nested(cls, t[6:-6]) if t.startswith("tuple[") and t.endswith(", ...]") else None
    if sub is not None:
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
            row[i] = float(_CHOICES[f.elem].index(v)) if f.elem in _CHOICES else float(v)
        elif f.kind == "optional_int":
            row[i] = NONE if v is None else float(v)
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
    if elem == "float":
        return float(v)
    return _CHOICES[elem][int(v)]  # a str field: elem is its name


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
        elif f.kind == "optional_int":
            values[f.name] = None if row[i] != row[i] else int(row[i])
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


# --- the parameters' view: BcuParams' numbers, flags and wheel tuples, built once -----------

_VIEW_TYPES: dict[str, Any] = {
    "float": np.float64,
    "int": np.int64,
    "bool": np.bool_,
    "tuple[float, float, float, float]": (np.float64, (_N,)),
}


def _type_name(t: Any) -> str:
    return t if isinstance(t, str) else getattr(t, "__name__", str(t))


def view_fields(cls: type) -> list[tuple[str, Any]]:
    """(name, numpy type) of every field and property of parameter class ``cls`` the view holds:
    those of the kinds in `_VIEW_TYPES` (a string, such as the BCU's ``strategy``, is no
    kernel's: a property gives its code)."""
    out = []
    for f in dataclasses.fields(cls):
        t = _type_name(f.type)
        if t in _VIEW_TYPES:
            out.append((f.name, _VIEW_TYPES[t]))
    for name, prop in inspect.getmembers(cls, lambda v: isinstance(v, property)):
        t = _type_name(prop.fget.__annotations__.get("return", ""))
        if t in _VIEW_TYPES:
            out.append((name, _VIEW_TYPES[t]))
    return out


class _Views:
    """The views of one parameter class: its fields, its NamedTuple and dtype, and the views of
    the parameter set seen last."""

    def __init__(self, cls: type) -> None:
        self.fields = view_fields(cls)
        self.tuple = collections.namedtuple(f"{cls.__name__}View", [n for n, _ in self.fields])
        self.dtype = np.dtype(self.fields)
        self.last: tuple[Any, Any, Any] = (None, None, None)  # (params, interpreted, compiled)


_CLASS_VIEWS: dict[type, _Views] = {}


def params_view(p: Any, compiled: bool) -> Any:
    """A kernel's ``pk`` for parameters ``p`` (a frozen dataclass): a one-element record array
    (compiled) or a one-element tuple of a NamedTuple (interpreted), the same fields and
    values; built once per parameter set."""
    views = _CLASS_VIEWS.get(type(p))
    if views is None:
        views = _CLASS_VIEWS.setdefault(type(p), _Views(type(p)))
    last = views.last
    if last[0] is not p:
        values = [getattr(p, n) for n, _ in views.fields]
        rec = np.zeros(1, dtype=views.dtype)
        rec[0] = tuple(values)
        last = (p, (views.tuple(*values),), rec)
        views.last = last  # one tuple: a thread reads a parameter set and its views together
    return last[2] if compiled else last[1]


class StepRows:
    """An ECU application's rows between its cycles and its step's kernel run on them: ``x``
    the state after the last cycle (the record ``state`` as its row to begin with), ``u`` the
    inputs row the application fills before each `run`. numpy rows when kernels run compiled
    (``ebus_msgs_py.kernels.available()`` as the rows are built: the kernel is then loaded, by
    ``warm(params)``, before the first cycle), lists when interpreted (``kernel.fn`` as it is),
    with the same results."""

    def __init__(
        self,
        kernel: kernels.Kernel,
        warm: Any,
        state: Any,
        params: Any,
        input_size: int,
        output_size: int,
    ) -> None:
        self.kernel = kernel
        self.compiled = kernels.available()
        kernel.prepare(warm, params)
        self.pk = params_view(params, self.compiled)
        x = to_row(state)
        n = len(x)
        if self.compiled:
            self.x, self.y = np.array(x), np.empty(n)
            self.u, self.out = np.zeros(input_size), np.empty(output_size)
        else:
            self.x, self.y = x, [0.0] * n
            self.u, self.out = [0.0] * input_size, [0.0] * output_size

    def run(self) -> list[float]:
        """One cycle of the kernel on the rows (the new state becomes ``x``); the outputs row
        as a list of floats."""
        if self.compiled:
            self.kernel.call(self.x, self.u, self.pk, self.y, self.out)
            out = self.out.tolist()
        else:
            self.kernel.fn(self.x, self.u, self.pk, self.y, self.out)
            out = list(self.out)
        self.x, self.y = self.y, self.x
        return out
