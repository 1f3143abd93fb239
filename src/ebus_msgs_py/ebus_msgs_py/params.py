"""The one parameter loader: every node's calibration and the graph's --params-file YAML.

Pure (no rclpy; the ROS side is `ebus_msgs_py.ros_params`). A node's parameters are one frozen
dataclass whose fields are made with `param` (description, range, unit, choices) and whose class
names its ROS node (``NODE``) and whether its ROS names are dotted (``DOTTED``: the first
underscore of the field name is a dot, ``vehicle_mass_kg`` <-> ``vehicle.mass_kg``). From that:

- `load` (YAML file or mapping, plus overrides) refuses unknown names by name (with the closest
  known one), reports every missing one, checks types, finiteness, ranges and choices;
- `check` (called by the dataclass's ``__post_init__``) does the per-field checks, so a params
  object built directly is checked the same way;
- `specs` gives the metadata the ROS node declares its ParameterDescriptors from;
- `read_params_file` / `apply_overrides` give the graph a node's flat dotted parameters.

Units: a field's unit is read from its name's suffix (`UNIT_SUFFIXES`, ``_nm_per_s`` -> N m/s);
a dimensionless number declares ``unit="1"``; a declared unit must agree with the suffix, and a
number without either is a programming error caught at first use. Every message has one shape::

    [FILE: ]NODE.NAME = VALUE: what is wrong (bound and unit)
    [FILE: ]NODE: unknown parameter(s) 'NAME' (did you mean 'KNOWN'?) / missing parameter(s) ...
    NODE: override of unknown parameter(s) 'NAME' (did you mean 'KNOWN'?)[, not in FILE]
"""

from __future__ import annotations

import copy
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import cache
from pathlib import Path
from typing import Any

import yaml


class ParameterError(ValueError):
    """A parameter set cannot be used; the message names the node, parameter (and file)."""


#: Name suffix -> unit, longest suffixes first (so ``_nm_per_pa`` wins over ``_pa``).
UNIT_SUFFIXES = (
    ("_j_kg_k", "J/(kg K)"),
    ("_nm_per_pa", "N m/Pa"),
    ("_nm_per_s", "N m/s"),
    ("_kg_m2", "kg m^2"),
    ("_kg_m3", "kg/m^3"),
    ("_rad_s", "rad/s"),
    ("_cycles", "cycles"),
    ("_1_s2", "1/s^2"),
    ("_nm_s", "N m s"),
    ("_mps2", "m/s^2"),
    ("_1_s", "1/s"),
    ("_mps", "m/s"),
    ("_ohm", "Ohm"),
    ("_pct", "%"),
    ("_rad", "rad"),
    ("_kg", "kg"),
    ("_m2", "m^2"),
    ("_m3", "m^3"),
    ("_nm", "N m"),
    ("_ah", "A h"),
    ("_pa", "Pa"),
    ("_m", "m"),
    ("_s", "s"),
    ("_n", "N"),
    ("_w", "W"),
    ("_v", "V"),
    ("_a", "A"),
    ("_k", "K"),
)
KINDS = {"float": "float", "int": "int", "bool": "bool", "str": "str", "tuple[float, ...]": "table"}


def unit_of_name(name: str) -> str | None:
    """The unit a parameter name's suffix states, or None."""
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return None


def param(
    doc: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    unit: str | None = None,
    lo_open: bool = False,
    choices: tuple[str, ...] | None = None,
    length: int | None = None,
) -> Any:
    """A parameter field: description, range [lo, hi] (``lo_open``: lo itself excluded), unit
    (default: from the name's suffix; "1" for a dimensionless number), string choices, table
    length. No default value: every value comes from the parameter file."""
    md = {"doc": doc, "lo": lo, "hi": hi, "unit": unit, "lo_open": lo_open}
    return field(metadata=md | {"choices": choices, "length": length})


@dataclass(frozen=True)
class Spec:
    """One parameter as the loader and the ROS node see it."""

    field_name: str
    name: str  # the ROS parameter name
    kind: str  # float | int | bool | str | table (a tuple of floats)
    unit: str  # "" for bool and str
    doc: str
    lo: float | None
    hi: float | None
    lo_open: bool
    choices: tuple[str, ...] | None
    length: int | None

    @property
    def bounds(self) -> str:
        """The allowed range with its unit, e.g. ``(0, 1] m`` (empty when unbounded)."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.lo is None:
            return ""
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}] {self.unit}".rstrip()

    @property
    def description(self) -> str:
        """The ROS ParameterDescriptor description: doc with range and unit."""
        if self.bounds:
            return f"{self.doc} ({self.bounds})"
        return f"{self.doc} [{self.unit}]" if self.unit else self.doc


def ros_name(cls: type, field_name: str) -> str:
    """The ROS name of a field: itself, or with its first underscore a dot when cls.DOTTED."""
    if getattr(cls, "DOTTED", False):
        group, _, rest = field_name.partition("_")
        return f"{group}.{rest}"
    return field_name


@cache
def specs(cls: type) -> dict[str, Spec]:
    """ROS name -> Spec of every field of the params dataclass ``cls``, in declaration order."""
    out = {}
    for f in fields(cls):
        md, kind = f.metadata, KINDS.get(str(f.type))
        if kind is None:
            raise TypeError(f"{cls.__name__}.{f.name}: unsupported parameter type {f.type}")
        named = unit_of_name(f.name)
        unit = md["unit"] if md["unit"] is not None else named
        if kind in ("bool", "str"):
            unit = ""
        elif unit is None:
            raise TypeError(f"{cls.__name__}.{f.name}: no unit (name suffix or unit='1')")
        elif named is not None and unit != named:
            raise TypeError(f"{cls.__name__}.{f.name}: unit {unit!r}, its name says {named!r}")
        name = ros_name(cls, f.name)
        out[name] = Spec(
            f.name, name, kind, unit, md["doc"], md["lo"], md["hi"], md["lo_open"],
            md["choices"], md["length"],
        )  # fmt: skip
    return out


def _problem(s: Spec, value: Any) -> str | None:
    """What is wrong with ``value`` for ``s`` (None: nothing)."""
    if s.kind == "bool":
        return None if isinstance(value, bool) else "expected true/false"
    if s.kind == "str":
        if not isinstance(value, str):
            return "expected a string"
        return None if not s.choices or value in s.choices else f"must be {s.bounds}"
    if s.kind == "table":
        if not isinstance(value, tuple) or (s.length is not None and len(value) != s.length):
            return f"expected a list of {s.length or 'any number of'} numbers"
        for v in value:
            if (p := _number_problem(s, v)) is not None:
                return f"element {v!r}: {p}"
        return None
    return _number_problem(s, value)


def _number_problem(s: Spec, value: Any) -> str | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return "expected a number"
    if s.kind == "int" and not isinstance(value, int):
        return "expected an integer"
    if not math.isfinite(value):
        return "not a finite number"
    if s.lo is None:
        return None
    low_bad = value <= s.lo if s.lo_open else value < s.lo
    return f"out of range {s.bounds}" if low_bad or value > s.hi else None


def check(params: Any) -> None:
    """Every field of ``params`` of its kind, finite and within its range, or ParameterError."""
    cls = type(params)
    for s in specs(cls).values():
        value = getattr(params, s.field_name)
        if (problem := _problem(s, value)) is not None:
            raise ParameterError(f"{cls.NODE}.{s.name} = {value!r}: {problem}")


def _coerce(s: Spec, value: Any) -> Any:
    """File/ROS value -> field value: ints as floats, integral floats as ints, lists as tuples.
    Anything else is passed on unchanged for `check` to refuse by name."""
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if s.kind == "float" and number:
        return float(value)
    if s.kind == "int" and isinstance(value, float) and value.is_integer():
        return int(value)
    if s.kind == "table" and isinstance(value, list | tuple):
        return tuple(
            float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value
        )
    return value


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested YAML mapping -> flat dotted ROS parameter names (``{a: {b: 1}}`` -> ``{a.b: 1}``)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out |= flatten(value, name + ".")
        else:
            out[name] = value
    return out


#: resolved path -> (text, parsed YAML): a parameter file is parsed once per process (a sweep
#: worker runs hundreds of points from the same shipped files). The file is still read every
#: time (microseconds) and parsed again when its text changed: no stale parameters, whatever
#: the file system's time stamps resolve.
_YAML_CACHE: dict[str, tuple[str, Any]] = {}


def _read_yaml(path: Path) -> Any:
    try:
        text = path.read_text()
        key = str(path.resolve())
        hit = _YAML_CACHE.get(key)
        if hit is None or hit[0] != text:
            hit = _YAML_CACHE[key] = (text, yaml.safe_load(text))
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(f"cannot read parameter file {path}: {exc}") from None
    return _copy_tree(hit[1])  # callers may change what they get; the cache stays as read


def _copy_tree(value: Any) -> Any:
    """A copy of parsed YAML (mappings, lists, immutable scalars) deep enough that no caller's
    change reaches the cache: copy.deepcopy's result, about ten times faster (a sweep plans
    and runs hundreds of points from the same files)."""
    if type(value) is dict:
        return {k: _copy_tree(v) for k, v in value.items()}
    if type(value) is list:
        return [_copy_tree(v) for v in value]
    if isinstance(value, dict | list | set):  # not what yaml.safe_load gives for our files
        return copy.deepcopy(value)
    return value


def _section(data: Mapping[str, Any], node: str) -> Mapping[str, Any] | None:
    """``data[node]['ros__parameters']`` (also under ``/node``), or None if there is no node."""
    for key in (node, f"/{node}"):
        if key in data:
            section = data[key]
            if not isinstance(section, Mapping) or not isinstance(
                section.get("ros__parameters"), Mapping
            ):
                raise ParameterError(f"{node}: expected a '{key}: ros__parameters:' mapping")
            return section["ros__parameters"]
    return None


def read_params_file(path: str | Path, node: str) -> dict[str, Any]:
    """The ``NODE: ros__parameters:`` section of a --params-file YAML, as flat dotted names."""
    path = Path(path)
    data = _read_yaml(path)
    try:
        section = _section(data, node) if isinstance(data, Mapping) else None
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
    if section is None:
        raise ParameterError(f"{path}: no '{node}: ros__parameters:' section")
    return flatten(section)


def _unknown(node: str, names: list[str], known: Any, what: str = "unknown") -> ParameterError:
    def hint(n: str) -> str:
        close = difflib.get_close_matches(n, list(known), n=1)
        return f"{n!r} (did you mean {close[0]!r}?)" if close else repr(n)

    listed = ", ".join(hint(n) for n in names)
    return ParameterError(f"{node}: {what} parameter(s) {listed}")


def apply_overrides(
    values: Mapping[str, Any],
    overrides: Mapping[str, Any] | None,
    node: str,
    source: str | Path | None = None,
) -> dict[str, Any]:
    """``values`` with ``overrides`` ({flat name: value}) replacing some; an override of a name
    ``values`` does not have is refused, naming it (and ``source``, where the names came from)."""
    out = dict(values)
    unknown = sorted(set(overrides or {}) - set(out))
    if unknown:
        exc = _unknown(node, unknown, out, "override of unknown")
        raise ParameterError(f"{exc}, not in {source}" if source is not None else str(exc))
    for name, value in (overrides or {}).items():
        # a whole number for a real parameter (``--param plant.sensor.accel_noise_mps2=0``) is
        # that real: a ROS node declared the parameter DOUBLE from the file and refuses an int
        if isinstance(out[name], float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        out[name] = value
    return out


def load(
    cls: type,
    source: str | Path | Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
) -> Any:
    """Build the params dataclass ``cls`` from a --params-file YAML path or a mapping.

    A mapping may be the whole file (``{NODE: {ros__parameters: {...}}}``), the
    ``ros__parameters`` mapping (nested by group or flat dotted names) or flat field names.
    ``overrides`` ({ROS name: value}) replace single values. Unknown names are refused (with the
    closest known name), every missing one is reported, and each value is checked (`check`).
    """
    node = cls.NODE
    where = ""
    if isinstance(source, str | Path):
        where = f"{source}: "
        data = _read_yaml(Path(source))
    else:
        data = source
    if isinstance(data, Mapping):
        try:
            section = _section(data, node)
        except ParameterError as exc:
            raise ParameterError(f"{where}{exc}") from None
        if section is not None:
            data = section
        elif isinstance(data.get("ros__parameters"), Mapping):
            data = data["ros__parameters"]
    if not isinstance(data, Mapping):
        raise ParameterError(f"{where}{node}: parameters must be a mapping, got {data!r}")
    known = specs(cls)
    values = flatten(data)
    bad = sorted(set(overrides or {}) - set(known))
    if bad:
        raise _unknown(node, bad, known, "override of unknown")
    values.update(overrides or {})
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ParameterError(f"{where}{_unknown(node, unknown, known)}")
    missing = [s for n, s in known.items() if n not in values]
    if missing:
        listed = "; ".join(f"{s.name} [{s.unit or s.kind}] ({s.doc})" for s in missing)
        raise ParameterError(f"{where}{node}: missing parameter(s) {listed}")
    kwargs = {s.field_name: _coerce(s, values[n]) for n, s in known.items()}
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        raise ParameterError(f"{where}{exc}") from None


def to_ros(params: Any) -> dict[str, Any]:
    """Flat ROS names -> values of ``params`` (tables as lists), in declaration order."""
    return {
        n: list(v) if isinstance(v := getattr(params, s.field_name), tuple) else v
        for n, s in specs(type(params)).items()
    }


def source_tree_file(module_file: str | Path, name: str) -> Path:
    """``ebus_abs_ws/params/NAME`` of the source tree a package module lives in (src/PKG/PKG/x.py).

    An installed package (colcon) has no such file: callers check ``is_file()``.
    """
    return Path(module_file).resolve().parents[3] / "ebus_abs_ws" / "params" / name
