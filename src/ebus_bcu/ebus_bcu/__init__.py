"""Brake control unit: phase-plane ABS, steady/dynamic torque split, baseline strategies, fail-safe; and the BCU node."""
