name: transition_high_low_50_laden
description: "Emergency stop at 50 km/h, dry asphalt then ice from 15 m (high to low mu)."
vehicle: {load: laden}
initial_speed_kmh: 50
road: {transition: {first: dry_asphalt, second: ice, at_m: 15}}
driver: {brake_at_s: 0.5, pedal: 1.0, pedal_rise_s: 0.15, steering: none}
duration_s: 25
