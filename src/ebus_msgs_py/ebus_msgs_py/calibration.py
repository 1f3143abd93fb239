"""Loading an ECU's calibration (a frozen dataclass of floats) from its --params-file YAML.

Pure (no rclpy). Each field carries ``{unit, min, max, doc}`` metadata (`spec`), which the ECU
node turns into read-only ROS ParameterDescriptors (EcuNode.declare_calibration_specs). The
dataclass itself checks the ranges; `load_params` checks presence, unknown keys and types, and
every error names the key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import field, fields
from pathlib import Path
from typing import Any

import yaml


class ParameterError(ValueError):
    """A parameter set cannot be used: names the key and the reason."""


def spec(unit: str, lo: float, hi: float, doc: str) -> Any:
    """A calibration field: unit, physical range and description."""
    return field(metadata={"unit": unit, "min": lo, "max": hi, "doc": doc})


def check_ranges(params: Any, node: str) -> None:
    """Every field finite and within its spec's [min, max]; ParameterError naming it if not."""
    for f in fields(params):
        v = getattr(params, f.name)
        lo, hi = f.metadata["min"], f.metadata["max"]
        if not isinstance(v, int | float) or not math.isfinite(v) or not lo <= v <= hi:
            raise ParameterError(
                f"{node}.{f.name}: {v!r} {f.metadata['unit']} outside [{lo}, {hi}]"
            )


def parameter_specs(cls: type) -> dict[str, dict[str, Any]]:
    """Parameter name -> {unit, min, max, doc} (for ROS ParameterDescriptors)."""
    return {f.name: dict(f.metadata) for f in fields(cls)}


def load_params(cls: type, node: str, source: str | Path | Mapping[str, Any]) -> Any:
    """Build the frozen params ``cls`` from a --params-file YAML path or a mapping.

    Accepts ``{node: {ros__parameters: {...}}}`` or the flat ``{...}``; every field is required
    and unknown keys are refused, naming the key.
    """
    if isinstance(source, str | Path):
        try:
            data = yaml.safe_load(Path(source).read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ParameterError(f"{source}: {exc}") from exc
    else:
        data = source
    if isinstance(data, Mapping) and node in data:
        data = data[node]
        if not isinstance(data, Mapping) or "ros__parameters" not in data:
            raise ParameterError(f"{node}: expected a 'ros__parameters' mapping")
        data = data["ros__parameters"]
    if not isinstance(data, Mapping):
        raise ParameterError(f"{node}: parameters must be a mapping, got {type(data).__name__}")
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ParameterError(f"{node}: unknown parameter(s) {unknown}; known: {names}")
    missing = [n for n in names if n not in data]
    if missing:
        raise ParameterError(f"{node}: missing parameter(s) {missing}")
    values = {}
    for n in names:
        v = data[n]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ParameterError(f"{node}.{n}: expected a number, got {v!r}")
        values[n] = float(v)
    return cls(**values)
