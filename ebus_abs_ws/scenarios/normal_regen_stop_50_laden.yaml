name: normal_regen_stop_50_laden
description: "Reference: moderate stop from 50 km/h on dry asphalt, 30 % pedal: regen blending, no ABS."
vehicle: {load: laden}
initial_speed_kmh: 50
road: {surface: dry_asphalt}
driver: {brake_at_s: 0.5, pedal: 0.3, pedal_rise_s: 0.5, steering: none}
duration_s: 20
