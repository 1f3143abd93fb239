"""The BCU's control laws and estimator formulas: pure functions of one wheel or one axle.

Phase plane (phase_plane.py: T_steady and T_dyna; phase_plane_abs.py: ABS entry, exit and the
steady-torque filter), the rule-based pneumatic ABS (rule_based.py), the axle regulation
(axle.py), the estimator's formulas (estimation.py) and the formulas they all share (common.py).
Below the strategies and the stages, which call them: a law imports only records, params (for
annotations), strategy_names and other laws, never a strategy, a stage or the step.
"""
