# MCU calibration (ROS 2 --params-file). Units are in the names; every value has a source or
# "assumed". The motor envelope must equal the plant's motor (tests/test_mcu_calibration.py).
mcu:
  ros__parameters:
    max_torque_nm: 2800.0            # assumed: central traction motor of a 12 m bus (TM4 SUMO HD class peak torque)
    max_power_w: 250000.0            # assumed: same motor class, peak mechanical power; base speed 89 rad/s
    regen_fade_full_rad_s: 40.0      # assumed: full regen above ~6 km/h road speed
    regen_fade_zero_rad_s: 10.0      # assumed: no regen below ~1.5 km/h (no reverse drive at standstill)
    efficiency: 0.92                 # assumed: motor + inverter, constant
    torque_rate_nm_per_s: 100000.0   # assumed: full torque in 28 ms, no slower than the motor's ~15 ms lag
    fault_ramp_nm_per_s: 50000.0     # assumed: full torque to zero in 56 ms on a lost request
    cycle_s: 0.01                    # DBC: GenMsgCycleTime of BCU_MotorTorqueRequest / MCU_Status
