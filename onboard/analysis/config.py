"""What the analysis needs besides the samples (pure data)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from onboard.analysis.uncertainty import ConstantsUncertainty
from onboard.errors import ConfigError
from onboard.physics.medium import AIR, Medium
from onboard.physics.params import Probe

#: The friction angles sands are met with (deg): 27-30 loose rounded grains to 40-45 dense angular
#: ones (Das, Principles of Geotechnical Engineering, typical drained friction angles of sands).
#: The trace gives K0 tan(phi) only, so with K0 known to 20 % phi itself is the prior's to bound.
SAND_PHI_RANGE_DEG = (27.0, 45.0)


@dataclass(frozen=True, slots=True)
class AnalysisConfig:
    """What the analysis needs besides the samples. ``rho0_kgm3`` (if known) sharpens rho_f."""

    probe: Probe
    gravity_mps2: float = 9.81
    rho0_kgm3: float | None = None
    resimulate: bool = True  # forward re-simulation of the fitted soil, for pictures and recordings
    full_scale_mps2: float | None = None  # the sensor's full scale, where known (wire: scale x 32767)
    uncertainty: ConstantsUncertainty = ConstantsUncertainty()  # of mu, K0 and the gain (1 sd, rel.)
    medium: Medium = AIR  # water: buoyancy, drag, added mass, effective overburden (physics.medium)
    #: the friction angles (deg) a frictional soil's phi is reported within where the data leave
    #: it there (onboard.analysis.phi_range); lunar regolith reaches 50 (Lunar Sourcebook, ch. 9)
    phi_range_deg: tuple[float, float] = SAND_PHI_RANGE_DEG

    def __post_init__(self) -> None:
        check_phi_range(self.phi_range_deg, "phi_range_deg")


def parse_phi_range(value: Any, where: str) -> tuple[float, float]:
    """A range of friction angles (deg) from ``"LO,HI"`` (a flag) or a pair of numbers (TOML);
    ConfigError(where) for anything else or a range :func:`check_phi_range` refuses."""
    parts = value.split(",") if isinstance(value, str) else value
    try:
        lo, hi = (float(x) for x in parts)
    except (TypeError, ValueError):
        raise ConfigError(where, f"must be two friction angles LO,HI (deg), got {value!r}") from None
    return check_phi_range((lo, hi), where)


def check_phi_range(value: tuple[float, float], where: str) -> tuple[float, float]:
    """``value`` if it is a range of friction angles 0 <= lo < hi <= 90 (deg); else ConfigError."""
    lo, hi = value
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi <= 90.0):
        raise ConfigError(where, f"must be friction angles 0 <= LO < HI <= 90 deg, got {lo:g},{hi:g}")
    return float(lo), float(hi)
