name: mcu_fault_wet_50_laden
description: "Emergency stop at 50 km/h wet; the MCU dies at 1.5 s: the BCU must fall back to friction-only ABS."
vehicle: {load: laden}
initial_speed_kmh: 50
road: {surface: wet_asphalt}
driver: {brake_at_s: 0.5, pedal: 1.0, pedal_rise_s: 0.15, steering: none}
duration_s: 12
faults:
  - {kind: node_stop, node: mcu, at_s: 1.5}
