"""The BCU's records as flat float rows: the layouts the compiled step reads and writes.

The BCU step (ebus_bcu/bcu.py) is written once, in numba's subset of Python, over flat float
rows (ebus_msgs_py/rows.py: how each kind of field is laid out, and the converters `to_row`,
`from_row`, `put`, `params_view`, re-exported here for the BCU's modules). This module names the
offsets the step's code reads: a field's place in a row is ``<PREFIX>_<FIELD>`` below (an offset
relative to the record's own row), never a literal index; a record nested in another sits at its
own offset (``BS_SUPERVISOR`` in a `BcuState` row) and a stage reads it at ``at + SV_FALLBACK``.
The ``strategy`` fields are the strategy's DBC code (strategy_names).
"""

from __future__ import annotations

from ebus_bcu import records as R
from ebus_bcu.strategy_names import STRATEGIES
from ebus_msgs_py.rows import (
    HISTORY_CAPACITY,
    HISTORY_SIZE,
    NONE,
    from_row,
    layout,
    params_view,
    put,
    string_field,
    to_row,
)

string_field("strategy", STRATEGIES)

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

__all__ = [
    "HISTORY_CAPACITY",
    "HISTORY_SIZE",
    "NONE",
    "from_row",
    "layout",
    "params_view",
    "put",
    "to_row",
]
