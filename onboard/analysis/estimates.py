"""Engineering estimates from the derived strength (labelled estimates; None outside validity).

* CBR from the undrained shear strength s_u (the fitted cohesion sigma_c, for cohesive and mixed soils):
  s_u ~= 23 kPa x CBR (Black 1961, "The calculation of laboratory and in-situ values of California
  Bearing Ratio from bearing capacity data", Geotechnique 11, 14-21; the paper's reference [14]).
  Valid for saturated fine-grained (cohesive) soils, CBR about 1-30 (s_u ~ 23-700 kPa). For frictional
  soils and gravels no strength-based correlation applies: CBR is None.
* Resilient modulus from CBR: Mr = 10.3 CBR MPa (Heukelom & Klomp 1962; fine-grained subgrades with
  CBR <= 10), else Mr = 17.6 CBR^0.64 MPa (AASHTO MEPDG, for 2 < CBR <= 75). None outside.
"""

from __future__ import annotations

import math

from onboard.report import SoilClass

SU_PER_CBR_PA = 23e3
CBR_VALID = (1.0, 30.0)


def cbr_from_cohesion(sigma_c_pa: float | None, soil_class: SoilClass) -> float | None:
    """CBR (%) after Black (1961) from the undrained strength; None where it does not apply."""
    if soil_class not in (SoilClass.COHESIVE, SoilClass.MIXED) or sigma_c_pa is None:
        return None
    if not math.isfinite(sigma_c_pa):
        return None
    cbr = sigma_c_pa / SU_PER_CBR_PA
    return cbr if CBR_VALID[0] <= cbr <= CBR_VALID[1] else None


def resilient_modulus_mpa(cbr: float | None) -> float | None:
    """Mr (MPa): Heukelom & Klomp for CBR <= 10, MEPDG 17.6 CBR^0.64 up to 75; None otherwise."""
    if cbr is None or not math.isfinite(cbr) or cbr <= 0:
        return None
    if cbr <= 10.0:
        return 10.3 * cbr
    if cbr <= 75.0:
        return float(17.6 * cbr**0.64)
    return None
