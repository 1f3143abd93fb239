"""The brake control unit's pure step: estimate, supervise, one strategy, actuate, warn.

One control cycle (``params.cycle_s``) is `bcu_cycle`: a kernel (ebus_msgs_py.kernels) written
once in numba's subset of Python over flat float rows (the layouts of ebus_bcu/rows.py: the whole
`BcuState` one row, the inputs one row, the outputs one row), run compiled, or interpreted on
lists with the same results bit for bit (``EBUS_COMPILED=0``, or without numba). No rclpy: the
BCU's application (app.py), which the node and the batch engine call, runs it on its rows once a
cycle; ``step(state, inputs, params) -> (state, outputs)`` runs it on the records (tests, tools).
It composes five stages, each a function of its own part of the state and the cycle's inputs:

1. ``stages/estimate.py``: reference speed, slip, wheel acceleration, sensor plausibility, mass,
   the phase-plane terms T_steady and T_dyna per wheel, the driver's demand torque.
2. ``stages/supervise.py``: MCU / CAN faults, the friction-only fallback, the shaft limits.
3. ``strategies/``: the strategy in effect (``params.strategy``, or ``friction_only`` in the
   fallback) from the registry: wheel torque targets or valve commands, the motor request.
4. ``stages/actuate.py``: valve states, the excluded-sensor select-low, the final motor clip.
5. ``stages/warning.py``: the ABS warning signal (UN R13 Annex 13 para 4.1).

The records they pass and remember are in records.py (their rows in rows.py), the laws they apply (phase plane,
rule-based ABS, axle regulation, the estimator's formulas) in ``laws/``. The strategies and the
normal-braking regen blend are described in docs/CONTROL.md.

Conventions (records.py, once for all stages): wheel order fl, fr, rl, rr; wheel brake
torque positive = braking; motor shaft torque positive = driving, negative = regenerative
braking; slip positive in braking; pressures gauge. The motor acts on the rear wheels through an
open differential: a shaft torque T gives -T i / 2 of braking torque at each rear wheel.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np

from ebus_bcu import params as _params_module
from ebus_bcu import pressure, records, rows, strategies, strategy_names
from ebus_bcu.laws import axle, common, estimation, phase_plane, phase_plane_abs, rule_based
from ebus_bcu.laws.common import clip
from ebus_bcu.params import BcuParams
from ebus_bcu.pressure import command_row
from ebus_bcu.records import N_WHEELS, REQUEST_NONE, BcuInputs, BcuOutputs, BcuState, EstimatorState
from ebus_bcu.rows import (
    BS_CONTROL,
    BS_CYCLES,
    BS_SUPERVISOR,
    BS_VALVES,
    BS_WARNING,
    CM_ABS_ACTIVE,
    CM_MOTOR_REQUEST,
    CM_PARTNER_TORQUE,
    CM_REGEN_INHIBIT,
    CM_T_STEADY_FILT,
    CM_UNSEEN_ERROR,
    CMD_REQUEST_MODE,
    COMMAND_SIZE,
    O_ABS_ACTIVE,
    O_FALLBACK,
    O_FAULT_MCU,
    O_FAULT_VCU,
    O_LAMP,
    O_MASS,
    O_MODULATOR_MASK,
    O_MOTOR_REQUEST,
    O_PRESSURE_TARGET,
    O_REQUEST_MODE,
    O_SENSOR_MASK,
    O_SLIP,
    O_STRATEGY,
    O_T_DYNA,
    O_T_STEADY,
    O_V_REF,
    O_VALVE_CMD,
    O_WHEEL_ACCEL,
    OUTPUT_SIZE,
    STATE_SIZE,
    SUP_FALLBACK,
    SUP_FAULT_MCU,
    SUP_FAULT_VCU,
    SUP_STRATEGY,
    SUPERVISION_SIZE,
    VALVE_SIZE,
    VS_CMD,
    params_view,
)
from ebus_bcu.stages import actuate as _actuate
from ebus_bcu.stages import estimate as _estimate
from ebus_bcu.stages import supervise as _supervise
from ebus_bcu.stages import warning
from ebus_bcu.stages.actuate import (
    ACT_ABS_ACTIVE,
    ACT_MOTOR_REQUEST,
    ACT_PARTNER_TORQUE,
    ACT_PRESSURE_TARGET,
    ACT_UNSEEN_ERROR,
    ACTUATION_SIZE,
    actuate_row,
)
from ebus_bcu.stages.estimate import (
    E_BRAKING,
    E_EXCLUDED,
    E_MASS,
    E_SLIP,
    E_T_DYNA,
    E_V_REF,
    E_WHEEL_ACCEL,
    ESTIMATE_SIZE,
    estimate_rows,
)
from ebus_bcu.stages.supervise import supervise_row
from ebus_bcu.stages.warning import (
    VERDICT_SIZE,
    WV_LAMP,
    WV_MODULATOR_FAULT_MASK,
    update_row,
    valve_cycle_row,
)
from ebus_bcu.strategies import (
    STRATEGY_CODE,
    friction_only,
    no_abs,
    proposed,
    proposed_plus,
    regen_only,
    strategy_row,
)
from ebus_bcu.strategies import base as _strategy_base
from ebus_bcu.strategy_names import STRATEGIES
from ebus_msgs_py import constants, kernels
from ebus_msgs_py import rows as _msgs_rows

NO_ABS_CODE = STRATEGIES.index("no_abs")  # its valves pass the driver's pressure: no self-check


def initial_state(params: BcuParams) -> BcuState:
    """State before the first cycle (reference speed taken from the first wheel speeds)."""
    return BcuState(estimator=EstimatorState(mass_kg=params.mass_initial_kg))


def step(state: BcuState, inputs: BcuInputs, params: BcuParams) -> tuple[BcuState, BcuOutputs]:
    """One BCU cycle on the records (the module docstring; `bcu_cycle` on their rows, compiled
    when ``ebus_msgs_py.kernels.available()``)."""
    check_inputs(inputs)
    x, y = rows.to_row(state), [0.0] * STATE_SIZE
    out = [0.0] * OUTPUT_SIZE
    run_cycle(x, rows.to_row(inputs), params, y, out)
    return rows.from_row(BcuState, y), rows.from_row(BcuOutputs, out)


def check_inputs(inputs: BcuInputs) -> None:
    """ValueError naming a wheel tuple of the wrong length (the rows have four per tuple)."""
    for name in ("wheel_speed_rad_s", "chamber_pressure_pa"):
        if len(getattr(inputs, name)) != N_WHEELS:
            raise ValueError(f"BcuInputs.{name}: expected {N_WHEELS} values (fl, fr, rl, rr)")


def run_cycle(x: Any, u: Any, params: BcuParams, y: Any, out: Any) -> None:
    """`bcu_cycle` on rows ``x``, ``u`` into ``y``, ``out``: compiled (numpy rows; lists are
    copied in and out) when kernels run compiled, else interpreted."""
    if kernels.available():
        xa, ya, oa = np.asarray(x, dtype=float), np.empty(STATE_SIZE), np.empty(OUTPUT_SIZE)
        KERNEL.call(xa, np.asarray(u, dtype=float), params_view(params, True), ya, oa)
        y[:], out[:] = ya, oa
    else:
        bcu_cycle(x, u, params_view(params, False), y, out)


# --- the kernel: one BCU cycle on the rows ----------------------------------------------------


def bcu_cycle(x: Any, u: Any, pk: Any, y: Any, out: Any) -> int:
    """One BCU cycle: state row ``x`` (`rows.STATE`) and input row ``u`` (`rows.INPUTS`) to the
    new state row ``y`` and the outputs row ``out`` (`rows.OUTPUTS`); ``pk`` holds the
    parameters' view at 0. The stages in the module docstring's order, each on its part of the
    state: ``y`` starts as a copy of ``x``; a stage reads what the step had before the cycle
    from ``x`` and what this cycle has produced so far from ``y``."""
    p = pk[0]
    for i in range(STATE_SIZE):
        y[i] = x[i]
    est = [0.0] * ESTIMATE_SIZE
    estimate_rows(x, u, p, y, est)
    abs_was_active = False
    for i in range(N_WHEELS):
        abs_was_active = abs_was_active or x[BS_CONTROL + CM_ABS_ACTIVE + i] != 0.0
    sup = [0.0] * SUPERVISION_SIZE
    supervise_row(x, y, BS_SUPERVISOR, u, abs_was_active, p, sup)
    # the friction_only regen latch ends when the pedal is released, whatever strategy runs
    if est[E_BRAKING] == 0.0:
        y[BS_CONTROL + CM_REGEN_INHIBIT] = 0.0
    cmd = [0.0] * COMMAND_SIZE
    strategy_row(int(sup[SUP_STRATEGY]), y, BS_CONTROL, est, sup, u, p, cmd)
    act = [0.0] * ACTUATION_SIZE
    actuate_row(x, y, BS_VALVES, BS_CONTROL, cmd, est, sup, u, p, act)
    m = BS_CONTROL
    for i in range(N_WHEELS):
        y[m + CM_ABS_ACTIVE + i] = act[ACT_ABS_ACTIVE + i]
        y[m + CM_PARTNER_TORQUE + i] = act[ACT_PARTNER_TORQUE + i]
        y[m + CM_UNSEEN_ERROR + i] = act[ACT_UNSEEN_ERROR + i]
    y[m + CM_MOTOR_REQUEST] = act[ACT_MOTOR_REQUEST]
    # no_abs has no ABS to check: its valves pass the driver's pressure (never cycled), so its
    # self-check cannot pass and the lamp stays lit, as for an ABS switched off
    if p.strategy_code != NO_ABS_CODE:
        wheel, valve = valve_cycle_row(y, BS_WARNING, est[E_BRAKING] != 0.0, p)
        if wheel >= 0:  # the power-up modulator cycle (pedal released, chambers empty)
            at = BS_VALVES + wheel * VALVE_SIZE
            command_row(x, at, valve, p, y, at)
    valve_cmd = [0.0] * N_WHEELS
    for i in range(N_WHEELS):
        valve_cmd[i] = y[BS_VALVES + i * VALVE_SIZE + VS_CMD]
    verdict = [0.0] * VERDICT_SIZE
    update_row(y, BS_WARNING, u, est, valve_cmd, p, verdict)
    y[BS_CYCLES] = x[BS_CYCLES] + 1.0
    put_outputs(out, y, est, sup, cmd, act, valve_cmd, verdict)
    return 0


def put_outputs(
    out: Any, y: Any, est: Any, sup: Any, cmd: Any, act: Any, valve_cmd: Any, verdict: Any
) -> None:
    """The outputs row ``out`` of the cycle (`BcuOutputs`' fields, by name)."""
    motor = act[ACT_MOTOR_REQUEST]
    mask = 0
    for i in range(N_WHEELS):
        out[O_VALVE_CMD + i] = valve_cmd[i]
        out[O_ABS_ACTIVE + i] = act[ACT_ABS_ACTIVE + i]
        out[O_SLIP + i] = est[E_SLIP + i]
        out[O_WHEEL_ACCEL + i] = est[E_WHEEL_ACCEL + i]
        out[O_T_STEADY + i] = y[BS_CONTROL + CM_T_STEADY_FILT + i]
        out[O_T_DYNA + i] = est[E_T_DYNA + i]
        out[O_PRESSURE_TARGET + i] = act[ACT_PRESSURE_TARGET + i]
        if est[E_EXCLUDED + i] != 0.0:
            mask += 1 << i
    out[O_MOTOR_REQUEST] = motor
    out[O_REQUEST_MODE] = cmd[CMD_REQUEST_MODE] if motor != 0.0 else float(REQUEST_NONE)
    out[O_FALLBACK] = sup[SUP_FALLBACK]
    out[O_FAULT_MCU] = sup[SUP_FAULT_MCU]
    out[O_FAULT_VCU] = sup[SUP_FAULT_VCU]
    out[O_SENSOR_MASK] = float(mask)
    out[O_STRATEGY] = sup[SUP_STRATEGY]
    out[O_V_REF] = est[E_V_REF]
    out[O_MASS] = est[E_MASS]
    out[O_LAMP] = verdict[WV_LAMP]
    out[O_MODULATOR_MASK] = verdict[WV_MODULATOR_FAULT_MASK]


KERNEL = kernels.Kernel(
    bcu_cycle,
    (
        estimation,
        phase_plane,
        common,
        phase_plane_abs,
        rule_based,
        axle,
        pressure,
        _estimate,
        _supervise,
        warning,
        _actuate,
        _strategy_base,
        proposed,
        friction_only,
        regen_only,
        no_abs,
        proposed_plus,
        strategies,
        sys.modules[__name__],
    ),
    "the BCU's step",
    compile_s=40.0,  # 39-40 s measured on the 2-core machine (docs/SPEED.md)
    # the modules whose constants the compiled code freezes (offsets, codes, valve states)
    hashed=(records, rows, _msgs_rows, strategy_names, constants, _params_module),
)


def prepare(p: BcuParams | None = None) -> None:
    """Load the compiled step now if kernels run compiled and it is not loaded yet, so that a
    BCU's first cycle does not wait for it (a realtime run would miss its first deadlines);
    ``p``: the BCU's parameters (None: the shipped ones)."""
    KERNEL.prepare(warm, p)


def warm(p: BcuParams | None = None) -> float:
    """Compile the step, or load it from numba's cache, now (scripts/test.sh runs this, so that
    parallel workers do not compile it each), with parameters ``p`` (None: the shipped ones);
    returns the seconds it took."""
    from ebus_bcu.params import load_bcu_params

    t0 = time.perf_counter()
    p = load_bcu_params() if p is None else p
    inp = BcuInputs(0.0, (0.0,) * N_WHEELS, (0.0,) * N_WHEELS, 0.0, 0.0, 0.0)
    KERNEL.call(
        np.array(rows.to_row(initial_state(p))),
        np.array(rows.to_row(inp)),
        params_view(p, True),
        np.empty(STATE_SIZE),
        np.empty(OUTPUT_SIZE),
    )
    return time.perf_counter() - t0


# --- CAN ---------------------------------------------------------------------------------------
TORQUE_REQUEST_LIMIT_NM = 4000.0  # DBC range of BCU_MotorTorqueRequest.TorqueRequest
REF_SPEED_LIMIT_KMH = 150.0  # DBC range of BCU_Status.VehicleRefSpeed


def frame_signals(outputs: BcuOutputs, params: BcuParams) -> dict[str, dict[str, float]]:
    """Signal dicts of BCU_MotorTorqueRequest and BCU_Status (physical values, within the DBC)
    of ``outputs`` (`frame_signals_row` on its row)."""
    return frame_signals_row(rows.to_row(outputs), STRATEGY_CODE[params.strategy])


def frame_signals_row(o: Any, code: int) -> dict[str, dict[str, float]]:
    """`frame_signals` of the outputs row ``o`` (`rows.OUTPUTS`; flags 1.0 / 0.0, as the
    frames carry them) of a BCU running strategy ``code``."""
    torque = clip(o[O_MOTOR_REQUEST], -TORQUE_REQUEST_LIMIT_NM, TORQUE_REQUEST_LIMIT_NM)
    a = O_ABS_ACTIVE
    return {
        "BCU_MotorTorqueRequest": {
            "AbsActive": 1.0 if o[a] or o[a + 1] or o[a + 2] or o[a + 3] else 0.0,
            "RequestMode": o[O_REQUEST_MODE],
            "TorqueRequest": torque,
            "Strategy": float(code),
        },
        "BCU_Status": {
            "AbsActiveFL": o[a],
            "AbsActiveFR": o[a + 1],
            "AbsActiveRL": o[a + 2],
            "AbsActiveRR": o[a + 3],
            "FallbackActive": o[O_FALLBACK],
            "FaultMcu": o[O_FAULT_MCU],
            "FaultVcu": o[O_FAULT_VCU],
            "FaultSensorMask": o[O_SENSOR_MASK],
            "AbsWarningLamp": o[O_LAMP],
            "Strategy": float(code),
            "VehicleRefSpeed": clip(o[O_V_REF] * 3.6, 0.0, REF_SPEED_LIMIT_KMH),
        },
    }
