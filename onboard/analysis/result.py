"""What the analysis of one impact returns: the report, plus the arrays behind it (for recordings and
pictures)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from onboard.report import SoilReport

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Kinematics:
    """The measured penetration, from contact to stop: time from contact (s), the bias-corrected
    specific force (m/s^2, positive toward the tail), velocity (m/s, positive down) and tip depth (m)."""

    t_s: FloatArray
    accel_mps2: FloatArray
    v_mps: FloatArray
    depth_m: FloatArray


@dataclass(frozen=True, slots=True)
class ModelFit:
    """The fitted model re-simulated forward on its own time grid (s from contact): its soil specific
    force and the partition into inertia, strength and friction (m/s^2), and its depth (m)."""

    t_s: FloatArray
    depth_m: FloatArray
    decel_mps2: FloatArray
    inertia_mps2: FloatArray
    strength_mps2: FloatArray
    friction_mps2: FloatArray


@dataclass(frozen=True, slots=True)
class ImpactAnalysis:
    report: SoilReport
    kinematics: Kinematics | None
    fit: ModelFit | None
