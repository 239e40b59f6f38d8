"""The soil's share of the reading, and the rest's (pure): what the soil fit takes as the soil's
specific force after a free fall, a steady descent in air, or a drop through water."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.config import AnalysisConfig
from onboard.analysis.kinematics import Descent, MeasuredImpact
from onboard.analysis.water import water_soil_accel

__all__ = ["other_share", "soil_accel"]

FloatArray = NDArray[np.float64]


def soil_accel(m: MeasuredImpact, cfg: AnalysisConfig) -> FloatArray:
    """The soil's share of the measured specific force on the kinematics grid (m/s^2). In a steady
    descent the brake that balanced the weight (drogue, tether, water) goes on acting as a quadratic
    drag, Mp g (v / v0)^2: it is taken off. In water (``cfg.medium``) the water's share is
    B/Mp + D(v)/Mp + (m_w/Mp) dv/dt (onboard.physics.medium): the drag at the impact velocity is
    what the descent's level leaves after buoyancy (the probe's own C_d where it shows no steady
    descent), drag and added mass while the tail is wet, dv/dt = g - a."""
    kin = m.kinematics
    if cfg.medium.water:
        return water_soil_accel(m, cfg.probe, cfg.medium, cfg.gravity_mps2)
    if m.descent is not Descent.STEADY:
        return kin.accel_mps2
    return kin.accel_mps2 - m.pre_level_mps2 * (kin.v_mps / m.impact_velocity_mps) ** 2


def other_share(m: MeasuredImpact, cfg: AnalysisConfig, soil_a: FloatArray) -> FloatArray | None:
    """The reading's share that is not the soil's (m/s^2, on the kinematics grid): the water's, or
    the brake's that held a steady descent in air; None where the soil acts alone (a free fall in
    air). The probe's dv/dt in the added-mass term is g minus the whole reading."""
    if cfg.medium.water or m.descent is Descent.STEADY:
        out: FloatArray = m.kinematics.accel_mps2 - soil_a
        return out
    return None
