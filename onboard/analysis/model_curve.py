"""The fitted model's soil specific force on the full-rate kinematics grid (pure)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.config import AnalysisConfig
from onboard.analysis.inversion import InversionResult
from onboard.physics.force import force_basis

FloatArray = NDArray[np.float64]


def model_curve(fit: InversionResult, z_m: FloatArray, v_mps: FloatArray, t_s: FloatArray,
                soil_a_mps2: FloatArray, cfg: AnalysisConfig, fluid_mps2: FloatArray | None = None
                ) -> FloatArray:
    """The soil's specific force (m/s^2) that ``fit`` gives at the kinematics' depths and speeds
    (times ``t_s`` from contact; depths as measured, the fit's contact shift taken off). The
    added-mass term takes dv/dt from a 1 ms smoothing of the measured ``soil_a_mps2``, then from
    the model itself: with the measured one the noise would come back amplified by the added
    mass. Under water dv/dt = g - (soil + water shares ``fluid_mps2``)."""
    x = np.array([fit.rho_f_kgm3, fit.sigma_c_pa, (fit.rho0_kgm3 - cfg.medium.overburden_offset_kgm3)
                  * math.tan(math.radians(fit.phi_deg))])
    zz = z_m - fit.contact_shift_m
    g, probe = cfg.gravity_mps2, cfg.probe
    dt = float(np.median(np.diff(t_s))) if t_s.size > 2 else 1e-4
    w = max(1, int(round(0.001 / dt)))
    a_s = np.convolve(soil_a_mps2, np.ones(w) / w, mode="same") if soil_a_mps2.size > w else soil_a_mps2
    other = fluid_mps2 if fluid_mps2 is not None else 0.0
    model: FloatArray = force_basis(zz, v_mps, g - a_s - other, probe, fit.beta, g) @ x / probe.mass_kg
    out: FloatArray = force_basis(zz, v_mps, g - model - other, probe, fit.beta, g) @ x / probe.mass_kg
    return out
