# VCU calibration (ROS 2 --params-file). Units are in the names; every value has a source or
# "assumed".
vcu:
  ros__parameters:
    pedal_deadband: 0.05                # assumed: pedal free play / light-switch travel, 1 (fraction of travel)
    pedal_saturation: 0.9               # assumed: full demand before the pedal's end stop, 1
    pedal_curve_exponent: 1.5           # assumed: progressive pedal feel, 1
    max_decel_mps2: 8.0                 # assumed: above dry-asphalt adhesion, so a full pedal exercises ABS
    standstill_speed_mps: 0.3           # assumed: ~1 km/h
    standstill_motor_speed_rad_s: 3.0   # assumed: ~0.8 km/h road speed (plant: total ratio 6.2, wheel radius 0.48 m)
    regen_torque_max_nm: 2500.0         # = params/mcu.yaml max_torque_nm (the motor peak torque)
    regen_power_max_w: 250000.0         # = params/mcu.yaml max_power_w (the motor peak power)
    soc_derate_start_pct: 90.0          # assumed: typical BMS charge derating onset
    soc_full_pct: 98.0                  # assumed: usable window top; no charge at and above it
