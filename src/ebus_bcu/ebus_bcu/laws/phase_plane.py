"""The phase-plane optimal brake torque (our reading of the paper's method: docs/CONTROL.md).

Quarter-vehicle design model of one wheel (braking positive, slip positive in braking):

    m_t dv/dt = -F_x,     J domega/dt = F_x r - T_b,     lambda = 1 - omega r / v

    dlambda/dt = ( -(1 - lambda) F_x / m_t - r (F_x r - T_b) / J ) / v

Asking for first-order error dynamics on the switching line dlambda/dt = -k (lambda - lambda*)
and solving for T_b gives T_opt = T_steady + T_dyna with

    T_steady = F_x (r + J (1 - lambda) / (r m_t))    slowly varying, holds the equilibrium
    T_dyna   = -(J v k / r) (lambda - lambda*)       fast, changes sign, corrects the error

The controller does not know the road: F_x is estimated from the measured deceleration and the
wheel's (estimated) load, F_x = m_t a with a = -accel_x, so F_x / m_t is the measured a itself.

The BCU runs at a fixed cycle dt with the torque held between samples. Used with the continuous
gain, the sampled loop decays by (1 - k dt) per cycle, i.e. faster than k (11 % at k dt = 0.2).
With ``discrete=True`` the gain k_d = (1 - exp(-k dt)) / dt is used instead, so the error decays
by exactly exp(-k dt) per cycle on the linearised model: the rate the user asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PhasePlaneTorque:
    """Both parts of T_opt for one wheel, N m at the wheel, braking positive."""

    steady_nm: float
    dyna_nm: float

    @property
    def total_nm(self) -> float:
        return self.steady_nm + self.dyna_nm


def effective_rate_1_s(k_1_s: float, dt_s: float, discrete: bool) -> float:
    """The gain used in T_dyna for a desired first-order rate k (see module docstring)."""
    if not discrete or dt_s <= 0.0:
        return k_1_s
    return (1.0 - math.exp(-k_1_s * dt_s)) / dt_s


def steady_torque_nm(
    fx_n: float, decel_mps2: float, slip: float, radius_m: float, inertia_kg_m2: float
) -> float:
    """T_steady = F_x r + J (1 - lambda) a / r, with a = F_x / m_t the deceleration (m/s^2)."""
    return fx_n * radius_m + inertia_kg_m2 * (1.0 - slip) * decel_mps2 / radius_m


def dyna_torque_nm(
    slip: float,
    slip_target: float,
    v_mps: float,
    radius_m: float,
    inertia_kg_m2: float,
    rate_1_s: float,
) -> float:
    """T_dyna = -(J v k / r) (lambda - lambda*): negative (release / drive) when slip is high."""
    return -(inertia_kg_m2 * v_mps * rate_1_s / radius_m) * (slip - slip_target)


def phase_plane_torque(
    fx_n: float,
    decel_mps2: float,
    slip: float,
    v_mps: float,
    slip_target: float,
    rate_1_s: float,
    radius_m: float,
    inertia_kg_m2: float,
) -> PhasePlaneTorque:
    """T_opt of one wheel; ``rate_1_s`` is the gain actually used (see `effective_rate_1_s`)."""
    return PhasePlaneTorque(
        steady_torque_nm(fx_n, decel_mps2, slip, radius_m, inertia_kg_m2),
        dyna_torque_nm(slip, slip_target, v_mps, radius_m, inertia_kg_m2, rate_1_s),
    )
