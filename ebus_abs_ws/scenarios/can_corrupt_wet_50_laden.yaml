name: can_corrupt_wet_50_laden
description: "Emergency stop at 50 km/h wet with 30 % of MCU_Status frames corrupted on the wire."
vehicle: {load: laden}
initial_speed_kmh: 50
road: {surface: wet_asphalt}
driver: {brake_at_s: 0.5, pedal: 1.0, pedal_rise_s: 0.15, steering: none}
duration_s: 12
faults:
  - {kind: frame_corrupt, frame: MCU_Status, probability: 0.3, seed: 7}
