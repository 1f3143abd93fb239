"""Vehicle control unit: driver brake demand, regen allowance, modes; and the VCU node."""
