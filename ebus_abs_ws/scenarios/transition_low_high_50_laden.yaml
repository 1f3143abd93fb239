name: transition_low_high_50_laden
description: "Emergency stop at 50 km/h, ice then dry asphalt from 15 m (low to high mu)."
vehicle: {load: laden}
initial_speed_kmh: 50
road: {transition: {first: ice, second: dry_asphalt, at_m: 15}}
driver: {brake_at_s: 0.5, pedal: 1.0, pedal_rise_s: 0.15, steering: none}
duration_s: 15
