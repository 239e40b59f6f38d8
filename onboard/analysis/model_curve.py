"""The fitted model's soil specific force on the full-rate kinematics grid (pure)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.config import AnalysisConfig
from onboard.analysis.inversion import InversionResult
from onboard.physics.force import force_basis

FloatArray = NDArray[np.float64]


def model_curve(fit: InversionResult, z_m: FloatArray, v_mps: FloatArray, cfg: AnalysisConfig,
                fluid_mps2: FloatArray | None = None) -> FloatArray:
    """The soil's specific force (m/s^2) that ``fit`` gives at the kinematics' depths and speeds
    (depths as measured, the fit's contact shift taken off), its added-mass term on its own dv/dt
    (BetaProblem.consistent_accel): with the measured one the noise would come back amplified by
    the added mass. Under water dv/dt = g - (soil + water shares ``fluid_mps2``)."""
    x = np.array([fit.rho_f_kgm3, fit.sigma_c_pa, (fit.rho0_kgm3 - cfg.medium.overburden_offset_kgm3)
                  * math.tan(math.radians(fit.phi_deg))])
    zz = z_m - fit.contact_shift_m
    g, probe = cfg.gravity_mps2, cfg.probe
    other = fluid_mps2 if fluid_mps2 is not None else 0.0
    zero = np.zeros_like(zz)
    a0 = force_basis(zz, v_mps, zero, probe, fit.beta, g) @ x / probe.mass_kg
    b = force_basis(zz, v_mps, zero + 1.0, probe, fit.beta, g) @ x / probe.mass_kg - a0
    out: FloatArray = (a0 + b * (g - other)) / (1.0 + b)
    return out
