"""Motor control unit: torque envelope, battery limits, CAN status; and the MCU node."""
