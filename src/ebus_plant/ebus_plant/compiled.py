"""The plant's cycle (``cycle.py``) compiled with numba, and the runner that steps it.

The cycle is written once, in ``cycle.py``. This module compiles *those very functions* (their
own code objects, re-bound to compiled copies of the formulas of ``tyre``, ``body``,
``pneumatics``, ``motor``, ``battery``, ``driveline`` they call) into one entry point that runs
a bus cycle's ten steps in one call: one call per 1 ms step would cost more in converting its
arguments than the arithmetic it saves (docs/SPEED.md). ``PlantCycle`` steps a run's plant
through it, or through the same functions interpreted: the results are the same bit for bit
(``tests/studies/test_plant_compiled.py``).

``EBUS_COMPILED``: ``0`` runs the cycle interpreted, ``1`` compiled; unset, compiled when numba
is importable, unless a command prefers otherwise for a short run (``preferred``,
``BREAK_EVEN_CYCLES``). Without numba (a colcon install without it) the cycle runs interpreted.
The compiled code is cached on disk by numba (``__pycache__``), keyed by a hash of the cycle's
sources (``SOURCE_HASH``): a source change recompiles, a stale cache is never used. The first
run in a fresh checkout compiles it and says so on the terminal (docs/SPEED.md states the cost).
The switch, the compiler, the cache key and the note are every kernel's: ``ebus_msgs_py.kernels``
(``available`` and ``preferred`` re-exported here).
"""

from __future__ import annotations

import collections
import dataclasses
import sys
import time
import types
from collections.abc import Sequence
from typing import Any

import numpy as np

from ebus_msgs_py import constants, kernels
from ebus_msgs_py.kernels import ENV_SWITCH, available, preferred  # noqa: F401 (re-exported)

from . import battery, body, cycle, driveline, motor, pneumatics, state, tyre
from .cycle import BAD_VALVE, OK, flatten, road_tuple, unflatten, valves_valid
from .plant import PlantConsts, PlantInputs, PlantState, plant_consts
from .road import Road

_FORMULA_MODULES = (tyre, body, pneumatics, motor, battery, driveline, cycle)

#: Cycles a process must simulate for the compiled kernels to pay for loading them (the plant's
#: and the estimate stage's: about 0.95 s against 0.67 ms saved a cycle, a break-even near 1,400
#: cycles; docs/SPEED.md): `one_run_prefers_compiled`'s threshold, on a scenario's duration_s,
#: which bounds its stop from above.
BREAK_EVEN_CYCLES = 1800

# --- the cycle's functions, compiled from their own code -----------------------------------


def _check_valve_cmd_compiled(valve_cmd: Any) -> None:
    """``pneumatics.check_valve_cmd`` in compiled code (``brake_circuit`` calls it): the same
    check, a constant message; the cycle checks its commands before, so that the caller raises
    the reference's message (``PlantCycle._raise``)."""
    if not valves_valid(valve_cmd):
        raise ValueError("valve_cmd: a valve state must be +1 inflate, 0 hold, -1 exhaust")


_KERNEL = kernels.Kernel(
    cycle.cycle,
    (*_FORMULA_MODULES, sys.modules[__name__]),
    "the plant's cycle",
    compile_s=20.0,  # 18-21 s measured (docs/SPEED.md)
    hashed=(state, constants),
    substitutes={pneumatics.check_valve_cmd: _check_valve_cmd_compiled},
)
_COMPILED = _KERNEL.memo  # original function -> its compiled copy
SOURCE_HASH = _KERNEL.source_hash


def hashed_modules() -> tuple[types.ModuleType, ...]:
    """The modules whose sources key the compiled cycle's cache (with ebus_msgs_py.kernels): every
    module a compiled function comes from, this one among them, and the state's layout."""
    return _KERNEL.hashed_modules


# --- the constants as NamedTuples (numba reads NamedTuples, not dataclasses) ----------------


def _tuple_type(cls: type) -> Any:
    """A NamedTuple class with the fields of constants dataclass ``cls``, defined in this
    module (numba's cache finds the argument types again by their module and name)."""
    nt = collections.namedtuple(f"{cls.__name__}Tuple", [f.name for f in dataclasses.fields(cls)])
    nt.__module__ = __name__
    return nt


BodyConstsTuple = _tuple_type(body.BodyConsts)
TyreConstsTuple = _tuple_type(tyre.TyreConsts)
PneumaticConstsTuple = _tuple_type(pneumatics.PneumaticConsts)
MotorConstsTuple = _tuple_type(motor.MotorConsts)
BatteryConstsTuple = _tuple_type(battery.BatteryConsts)
DrivelineConstsTuple = _tuple_type(driveline.DrivelineConsts)
_TUPLE_TYPES = {
    body.BodyConsts: BodyConstsTuple,
    tyre.TyreConsts: TyreConstsTuple,
    pneumatics.PneumaticConsts: PneumaticConstsTuple,
    motor.MotorConsts: MotorConstsTuple,
    battery.BatteryConsts: BatteryConstsTuple,
    driveline.DrivelineConsts: DrivelineConstsTuple,
}


def _as_tuple(obj: Any) -> Any:
    return _TUPLE_TYPES[type(obj)](*(getattr(obj, f.name) for f in dataclasses.fields(obj)))


def _delays(pk: Any, dt_s: float) -> tuple[int, int]:
    """(line, hose) delays in steps, as ``plant.step`` rounds them."""
    delay = pneumatics.delay_steps
    return delay(pk.line_dead_time_s, dt_s), delay(pk.modulator_line_delay_s, dt_s)


def loaded() -> bool:
    """Whether this process has compiled or loaded the cycle already (its cost is paid)."""
    return _KERNEL.loaded()


def one_run_prefers_compiled(duration_s: float) -> bool:
    """For a process that runs one stop of at most ``duration_s``: whether the compiled kernels
    pay for loading them (or the plant's is loaded already). The results are the same either
    way."""
    return loaded() or duration_s / 0.01 >= BREAK_EVEN_CYCLES


def compiled_cycle() -> Any:
    """The compiled cycle's numba dispatcher (compiled, or loaded from numba's cache, on first
    call); RuntimeError when the compiled plant is not available."""
    return _KERNEL.dispatcher()


class PlantCycle:
    """One run's plant cycle: ``advance`` = ``PlantSimulator.advance_cycle``'s ten steps, through
    the compiled entry point (``compiled=True``) or the same functions interpreted."""

    def __init__(
        self,
        params: Any,
        road: Road,
        driver: Any,
        modulator_faults: Sequence[Any],
        dt_s: float,
        state: PlantState | None = None,
        *,
        compiled: bool,
    ) -> None:
        """``driver``: a ``driver.Driver``; ``modulator_faults``: rows with wheel, at_s, valve.
        ``state``: the run's initial state, to compile (or load from the cache) now with a
        cycle of no steps, so that a realtime run's first cycle does not wait for it."""
        self.compiled = compiled
        self.dt_s = dt_s
        self.n_line, self.n_hose = _delays(plant_consts(params).pneumatic, dt_s)
        self.set_params(params)
        self.road = road_tuple(road)
        faults = [float(v) for f in modulator_faults for v in (f.wheel, f.at_s, f.valve)]
        row = driver.row(params)
        seen = [0.0] * (cycle.SIGHT * driver.sights_kept(params, dt_s))
        self._err: Any = [0.0] * 8
        if compiled:
            self.faults, self.driver = np.array(faults), np.array(row)
            self.seen, self.seen_at = np.array(seen), np.zeros(2, dtype=np.int64)
            self._err = np.zeros(8)
            compiled_cycle()  # RuntimeError now if it is not available
        else:
            self.faults, self.driver, self.seen, self.seen_at = faults, row, seen, [0, 0]
        self._entry: Any = None  # the compiled entry point for this run's argument types
        self._state: PlantState | None = None  # the state self._x holds
        self._x: Any = None
        if state is not None and compiled:
            self.advance(state, (1, 1, 1, 1), 0.0, 0.0, 0)

    def set_params(self, params: Any) -> None:
        """The plant's parameters from now on (a run's supply cut changes them mid-run); the
        delay lines keep their lengths."""
        c: PlantConsts = plant_consts(params)
        if _delays(c.pneumatic, self.dt_s) != (self.n_line, self.n_hose):
            raise ValueError("a change of parameters mid-run may not change the delay lines")
        self.consts = c[1:]
        if self.compiled:
            self.consts = tuple(_as_tuple(k) for k in self.consts)

    def advance(
        self, state: PlantState, valves: tuple[int, ...], torque: float, t0_s: float, n_steps: int
    ) -> PlantState:
        """``n_steps`` plant steps from ``state`` with the commands held (ValueError as
        ``plant.step`` raises it for a bad input, the state then unchanged)."""
        if state is self._state and self._x is not None:
            x = self._x
        else:
            x = flatten(state, self.n_line, self.n_hose)
            if self.compiled:
                x = np.array(x, dtype=np.float64)
        y = np.empty_like(x) if self.compiled else [0.0] * len(x)
        args = (
            x,
            y,
            self._err,
            valves,
            torque,
            t0_s,
            self.dt_s,
            n_steps,
            self.n_line,
            self.n_hose,
            self.consts,
            self.road,
            self.faults,
            self.driver,
            self.seen,
            self.seen_at,
        )
        if not self.compiled:
            code = cycle.cycle(*args)
        elif self._entry is None:
            # through numba's dispatcher once (it compiles or loads the cache for these types),
            # then its entry point for them: the dispatcher would type the six constant sets
            # again every call (20 us of a 35 us call, measured)
            code, self._entry = _KERNEL.first_call(args)
        else:
            code = self._entry(args)
        if code != OK:
            self._raise(code)
        self._x = y
        self._state = unflatten(y.tolist() if self.compiled else y, self.n_line)
        return self._state

    def _raise(self, code: int) -> None:
        e = self._err
        acting = (int(e[1]), int(e[2]), int(e[3]), int(e[4]))
        if code == BAD_VALVE:
            pneumatics.check_valve_cmd(acting)  # raises plant.step's message
        u = PlantInputs(acting, float(e[5]), float(e[6]), float(e[7]))
        raise ValueError(f"non-finite plant input or step: {u!r}, dt_s={self.dt_s!r}")


def warm() -> float:
    """Compile the cycle, or load it from numba's cache, now (scripts/test.sh and set-up run
    this, so that parallel workers do not compile it each); returns the seconds it took."""
    from .driver import Driver
    from .params import default_params_path, load_plant_params
    from .plant import initial_state
    from .road import road_from_spec

    t0 = time.perf_counter()
    p = load_plant_params(default_params_path("laden"))
    road = road_from_spec({"surface": "dry_asphalt"}, p.tyre_set)
    PlantCycle(p, road, Driver({}), (), 1e-3, initial_state(p, 10.0, 0.6), compiled=True)
    return time.perf_counter() - t0
