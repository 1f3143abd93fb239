"""The brake control unit's pure step: estimate, supervise, one strategy, actuate, warn.

``step(state, inputs, params) -> (state, outputs)`` runs one control cycle (``params.cycle_s``).
No rclpy: the BCU node and the batch engine call this very function. It composes five stages,
each a pure function of its own state and the cycle's inputs:

1. ``stages/estimate.py``: reference speed, slip, wheel acceleration, sensor plausibility, mass,
   the phase-plane terms T_steady and T_dyna per wheel, the driver's demand torque.
2. ``stages/supervise.py``: MCU / CAN faults, the friction-only fallback, the shaft limits.
3. ``strategies/``: the strategy in effect (``params.strategy``, or ``friction_only`` in the
   fallback) from the registry: wheel torque targets or valve commands, the motor request.
4. ``stages/actuate.py``: valve states, the excluded-sensor select-low, the final motor clip.
5. ``stages/warning.py``: the ABS warning signal (UN R13 Annex 13 para 4.1).

The records they pass and remember are in records.py, the laws they apply (phase plane,
rule-based ABS, axle regulation, the estimator's formulas) in ``laws/``. The strategies and the
normal-braking regen blend are described in docs/CONTROL.md.

Conventions (records.py, once for all stages): wheel order fl, fr, rl, rr; wheel brake
torque positive = braking; motor shaft torque positive = driving, negative = regenerative
braking; slip positive in braking; pressures gauge. The motor acts on the rear wheels through an
open differential: a shaft torque T gives -T i / 2 of braking torque at each rear wheel.
"""

from __future__ import annotations

from dataclasses import replace

from ebus_bcu import strategies
from ebus_bcu.laws.common import clip
from ebus_bcu.params import BcuParams
from ebus_bcu.pressure import command
from ebus_bcu.records import REQUEST_NONE, BcuInputs, BcuOutputs, BcuState, EstimatorState
from ebus_bcu.stages import warning
from ebus_bcu.stages.actuate import actuate
from ebus_bcu.stages.estimate import estimate
from ebus_bcu.stages.supervise import supervise
from ebus_bcu.strategies import STRATEGY_CODE
from ebus_bcu.strategies.no_abs import NoAbs


def initial_state(params: BcuParams) -> BcuState:
    """State before the first cycle (reference speed taken from the first wheel speeds)."""
    return BcuState(estimator=EstimatorState(mass_kg=params.mass_initial_kg))


def step(state: BcuState, inputs: BcuInputs, params: BcuParams) -> tuple[BcuState, BcuOutputs]:
    """One BCU cycle. See the module docstring for the stages."""
    estimator, est = estimate(state.estimator, inputs, params)
    supervisor, sup = supervise(state.supervisor, inputs, any(state.control.abs_active), params)
    # the friction_only regen latch ends when the pedal is released, whatever strategy runs
    memory = state.control
    if memory.regen_inhibit and not est.braking:  # (a frozen value: replaced only if it changes)
        memory = replace(memory, regen_inhibit=False)
    memory, cmd = strategies.get(sup.strategy).command(est, sup, inputs, memory, params)
    valves, act = actuate(
        state.valves,
        cmd,
        memory.abs_active,
        memory.partner_torque_nm,
        memory.unseen_error_pa_s,
        est,
        sup,
        inputs,
        params,
    )
    memory = replace(
        memory,
        abs_active=act.abs_active,
        motor_request_nm=act.motor_request_nm,
        partner_torque_nm=act.partner_torque_nm,
        unseen_error_pa_s=act.unseen_error_pa_s,
    )
    # no_abs has no ABS to check: its valves pass the driver's pressure (never cycled), so its
    # self-check cannot pass and the lamp stays lit, as for an ABS switched off
    warn_state, pulse = state.warning, None
    if params.strategy != NoAbs.name:
        warn_state, pulse = warning.valve_cycle(state.warning, est.braking, params)
    if pulse is not None:  # the power-up modulator cycle (pedal released, chambers empty)
        wheel, valve = pulse
        valves = tuple(
            command(state.valves[i], valve, params) if i == wheel else v
            for i, v in enumerate(valves)
        )
    warn_state, warn = warning.update(warn_state, inputs, est, tuple(v.cmd for v in valves), params)
    new_state = BcuState(estimator, supervisor, memory, valves, warn_state, state.cycles + 1)
    motor = act.motor_request_nm
    outputs = BcuOutputs(
        valve_cmd=tuple(v.cmd for v in valves),
        motor_torque_request_nm=motor,
        request_mode=cmd.request_mode if motor != 0.0 else REQUEST_NONE,
        abs_active=act.abs_active,
        fallback_active=sup.fallback,
        fault_mcu=sup.fault_mcu,
        fault_vcu=sup.fault_vcu,
        fault_sensor_mask=est.sensor_fault_mask,
        strategy=sup.strategy,
        v_ref_mps=est.v_ref_mps,
        mass_estimate_kg=est.mass_kg,
        slip=est.slip,
        wheel_accel_mps2=est.wheel_accel_mps2,
        t_steady_nm=memory.t_steady_filt_nm,
        t_dyna_nm=est.t_dyna_nm,
        pressure_target_pa=act.pressure_target_pa,
        abs_warning_lamp=warn.lamp,
        fault_modulator_mask=warn.modulator_fault_mask,
    )
    return new_state, outputs


# --- CAN ---------------------------------------------------------------------------------------
TORQUE_REQUEST_LIMIT_NM = 4000.0  # DBC range of BCU_MotorTorqueRequest.TorqueRequest
REF_SPEED_LIMIT_KMH = 150.0  # DBC range of BCU_Status.VehicleRefSpeed


def frame_signals(outputs: BcuOutputs, params: BcuParams) -> dict[str, dict[str, float]]:
    """Signal dicts of BCU_MotorTorqueRequest and BCU_Status (physical values, within the DBC)."""
    code = STRATEGY_CODE[params.strategy]
    torque = clip(
        outputs.motor_torque_request_nm, -TORQUE_REQUEST_LIMIT_NM, TORQUE_REQUEST_LIMIT_NM
    )
    fl, fr, rl, rr = (1.0 if a else 0.0 for a in outputs.abs_active)
    return {
        "BCU_MotorTorqueRequest": {
            "AbsActive": 1.0 if any(outputs.abs_active) else 0.0,
            "RequestMode": float(outputs.request_mode),
            "TorqueRequest": torque,
            "Strategy": float(code),
        },
        "BCU_Status": {
            "AbsActiveFL": fl,
            "AbsActiveFR": fr,
            "AbsActiveRL": rl,
            "AbsActiveRR": rr,
            "FallbackActive": 1.0 if outputs.fallback_active else 0.0,
            "FaultMcu": 1.0 if outputs.fault_mcu else 0.0,
            "FaultVcu": 1.0 if outputs.fault_vcu else 0.0,
            "FaultSensorMask": float(outputs.fault_sensor_mask),
            "AbsWarningLamp": 1.0 if outputs.abs_warning_lamp else 0.0,
            "Strategy": float(code),
            "VehicleRefSpeed": clip(outputs.v_ref_mps * 3.6, 0.0, REF_SPEED_LIMIT_KMH),
        },
    }
