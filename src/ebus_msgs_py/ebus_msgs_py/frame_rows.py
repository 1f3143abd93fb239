"""A received CAN frame as a block of an ECU kernel's input row, and the DBC bounds a kernel
clips a sent value to (ebus_msgs_py.kernels; the MCU's and the VCU's steps use these).

A received frame in a row (`frame_fields`, `put_frame`): a flag for "no values yet", the
receiver's verdict as its index in `E2EStatus` (``E2E_*``), then each signal the step reads
(NaN when the values lack it). `signal_bounds` and `saturate` are `SignalSpec.saturate` in
numba's subset: a measurement saturated at its signal's range, a limit first rounded down to the
signal's resolution (a limit is never reported higher than it is).
"""

from __future__ import annotations

import math
import types
from typing import Any

from ebus_msgs_py.can import dbc_path, matrix
from ebus_msgs_py.e2e import E2EStatus

#: the DBC as a kernel's hashed source (`ebus_msgs_py.kernels.Kernel`'s ``hashed``): a kernel
#: whose constants come from the DBC recompiles when the DBC changes
DBC_SOURCE = types.ModuleType("ebus_msgs_py.ebus_dbc")
DBC_SOURCE.__file__ = dbc_path()

#: a receiver verdict in a row: its index in E2EStatus; the codes a consumer may act on
E2E_CODE = {s: float(i) for i, s in enumerate(E2EStatus)}
E2E_VALID = tuple(E2E_CODE[s] for s in E2EStatus if s.valid)
E2E_OK = E2E_CODE[E2EStatus.OK]
E2E_TIMEOUT = E2E_CODE[E2EStatus.TIMEOUT]
E2E_NO_DATA = E2E_CODE[E2EStatus.NO_DATA]


def frame_fields(prefix: str, signals: tuple[str, ...]) -> list[tuple[str, str]]:
    """The fields of a received frame's block in a row record (`dataclasses.make_dataclass`):
    ``<prefix>_none``, ``<prefix>_status``, then ``<prefix>_<signal>`` for each of ``signals``."""
    return [(f"{prefix}_none", "bool"), (f"{prefix}_status", "int")] + [
        (f"{prefix}_{name}", "float") for name in signals
    ]


def put_frame(
    u: Any, at: int, slots: tuple[tuple[str, int], ...], values: Any, status: E2EStatus
) -> None:
    """A received frame's values (None: none yet) and verdict into the inputs row ``u``: the
    flag at ``at``, the verdict's code after it, each signal at its offset in ``slots``."""
    u[at] = 1.0 if values is None else 0.0
    u[at + 1] = E2E_CODE[status]
    get = (values or {}).get
    for name, i in slots:
        u[i] = float(get(name, math.nan))


def signal_bounds(frame: str, name: str) -> tuple[float, float, float]:
    """(minimum, maximum, scale) of signal ``name`` of ``frame`` in the DBC."""
    sig = matrix().frame(frame).signals[name]
    return float(sig.minimum), float(sig.maximum), float(sig.scale)


def saturate(value: float, bounds: tuple[float, float, float], floor: bool) -> float:
    """``value`` clipped into a signal's range ``bounds`` (`signal_bounds`); ``floor`` first
    rounds it down to the signal's resolution (`SignalSpec.saturate`)."""
    lo, hi, scale = bounds
    if floor:
        value = math.floor(value / scale + 1e-9) * scale
    return min(max(value, lo), hi)
