name: split_mu_50_laden
description: "Emergency stop at 50 km/h, dry asphalt left, ice right, driver steering: none."
vehicle: {load: laden}
initial_speed_kmh: 50
road: {split: {left: dry_asphalt, right: ice}}
driver: {brake_at_s: 0.5, pedal: 1.0, pedal_rise_s: 0.15, steering: none}
duration_s: 15
