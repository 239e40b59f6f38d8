"""Soil class from the trace signature and the fitted strength law (pure).

At high impact speed inertia dominates and sand and clay both peak at cone burial, so the raw peak
position says little. The classifier looks at what the velocity-dependent part leaves:

* strength law: the frictional law (strength grows with depth, sigma_c = 0) and the cohesive law (a
  constant strength, phi = 0) are both fitted; the difference of their chi2, in units of the residual
  variance, is the evidence for one over the other (a likelihood ratio);
* spikes: grain contacts in the residual of the smooth fit (onboard.analysis.spikes) mark gravel
  (grain-supported, frictional matrix) or a mixed soil (coarse grains in a cohesive matrix).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard.analysis.inversion import InversionResult, StrengthLaw
from onboard.analysis.spikes import Spikes
from onboard.physics.medium import Medium
from onboard.report import SoilClass

#: Spikes needed to call a soil grainy (one clear grain contact in a smooth matrix makes it mixed).
MIN_SPIKES = 1
#: Evidence (delta chi2 / sigma_eff^2) that moves the confidence by e between the two laws.
EVIDENCE_SCALE = 4.0
#: How sharply the spike count says grains or none: on validation/set no sand or clay showed a
#: spike and one gravel of 60 grainy drops none, so no spike leaves about 5 % for grains (the
#: former slope, 1.5, left 32 % and held every sand's and clay's confidence under 0.68).
GRAIN_EVIDENCE_SLOPE = 6.0
#: A lone spike calls the soil mixed; it may be a gravel whose other contacts went unseen.
ONE_SPIKE_CONFIDENCE = 0.68


#: A clay is no weaker than at its liquid limit, where s_u is about 1.7 kPa (Wroth & Wood 1978,
#: Can. Geotech. J. 15, 137-145), so sigma_c = 2 s_u (docs/analysis.md, the estimates) of at least
#: 3.4 kPa; wetter, the ground is a slurry. A cohesive fit weaker than that explains a trace whose
#: strength the inertia swamps (a sand at speed, at low gravity above all): the validation sets'
#: 23 cohesive reports below 3.3 kPa were all sands, their weakest clay fitted 7 kPa. Not under
#: water, where fluid mud is ground.
SIGMA_C_SOIL_MIN_PA = 3400.0


def softest_clay_pa(medium: Medium) -> float:
    """The weakest cohesive fit that is a clay (Pa): none under water, where fluid mud is ground."""
    return 0.0 if medium.water else SIGMA_C_SOIL_MIN_PA


@dataclass(frozen=True, slots=True)
class Classification:
    soil_class: SoilClass
    confidence: float
    law: StrengthLaw
    cohesive_evidence: float  # > 0 favours the cohesive law
    spike_count: int


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-max(min(x, 50.0), -50.0)))


#: Contact spacing over the impulse diameter that separates a grain-supported gravel (about 1: grains
#: touch) from a matrix-supported mixed soil (several diameters of matrix between grains). A gravel
#: whose every other contact stays under the noise reads its close gaps two spacings wide, up to
#: 2 x 1.25 = 2.5 diameters; a mixed soil's grains lie 3 or more apart: the split between.
SPACING_RATIO_SPLIT = 2.75
#: How sharply the spacing says gravel or mixed, per unit of log(ratio / split): the two lie close
#: (2.5 and 3, a log step of 0.18), and at 3 the spacing of a mixed soil's grains is already clear
#: (over thirteen main sets 2 of the about 190 mixed soils on sand read under 2.75, at 2.07 and
#: 2.15): a mixed soil's median 3.8 reads 0.87, as it did about the split at 2 with half this slope.
SPACING_EVIDENCE_SLOPE = 6.0


#: A matrix whose frictional fit leaves this many times the cohesive fit's RMS is a clay's (its
#: plateau no strength growing with depth can follow), whatever the grains' spacing says. Over the
#: eleven main sets (1320 drops) the ratio between the grains was 0.04-1.9 in every gravel and
#: mixed soil on sand, 7.9-445 in every mixed soil on clay.
CLAY_MATRIX_RMS_RATIO = 4.0


def _clay_matrix(fr: InversionResult, co: InversionResult, min_sigma_c_pa: float) -> bool:
    """Does the matrix fit say clay beyond doubt: the frictional law's RMS over
    CLAY_MATRIX_RMS_RATIO times the cohesive law's, with a clay's strength?"""
    return (fr.success and co.success and co.sigma_c_pa >= min_sigma_c_pa
            and fr.rms_mps2 > CLAY_MATRIX_RMS_RATIO * co.rms_mps2)


def classify(fits: dict[StrengthLaw, InversionResult], spikes: Spikes,
             cohesive_share: float, spacing_ratio: float | None = None,
             min_sigma_c_pa: float = SIGMA_C_SOIL_MIN_PA) -> Classification:
    """Decide the class. ``cohesive_share`` is sigma_c's share of the strength at the final depth in
    the fit with both strength parameters free (0 = purely frictional, 1 = purely cohesive);
    ``spacing_ratio`` the grain contacts' spacing over their impulse diameter (None: unknown, the
    matrix law decides between gravel and a mixed soil). A smooth soil whose cohesive fit is
    weaker than ``min_sigma_c_pa`` is no clay: frictional, at a confidence of at most a half (the
    class then rests on that bound, not on the trace)."""
    fr, co = fits[StrengthLaw.FRICTIONAL], fits[StrengthLaw.COHESIVE]
    s2 = max(fr.sigma_eff_mps2, co.sigma_eff_mps2) ** 2
    evidence = (fr.chi2 - co.chi2) / s2 if s2 > 0 and math.isfinite(s2) else 0.0
    # the free fit's split of the strength is a second, independent vote (weak at high speed)
    vote = (cohesive_share - 0.5) * 4.0
    p_coh = _sigmoid(evidence / EVIDENCE_SCALE + vote)
    grainy = spikes.count >= MIN_SPIKES
    p_grain = _sigmoid((spikes.count - MIN_SPIKES + 0.5) * GRAIN_EVIDENCE_SLOPE)
    if grainy:
        if spikes.count == 1:  # one grain alone in its matrix: matrix-supported (or a gravel
            # whose other grains went unseen: the rule's own doubt)
            cls = SoilClass.MIXED
            law = StrengthLaw.COHESIVE_FRICTIONAL
            conf = ONE_SPIKE_CONFIDENCE
        elif spacing_ratio is not None and spacing_ratio > 0:
            # a grain-supported gravel has a sand's smooth part; a mixed soil's matrix may have
            # cohesion and friction both (sandy clay, clayey sand): both are fitted
            p_mixed = _sigmoid(SPACING_EVIDENCE_SLOPE * math.log(spacing_ratio / SPACING_RATIO_SPLIT))
            cls = SoilClass.MIXED if p_mixed > 0.5 else SoilClass.GRAVEL
            conf = p_grain * max(p_mixed, 1 - p_mixed)
            if cls is SoilClass.GRAVEL and _clay_matrix(fr, co, min_sigma_c_pa):
                # grains close together by chance in a clay: a gravel's matrix is no clay
                cls, conf = SoilClass.MIXED, p_grain * max(p_coh, 0.5)
            law = StrengthLaw.COHESIVE_FRICTIONAL if cls is SoilClass.MIXED else StrengthLaw.FRICTIONAL
        else:
            cls = SoilClass.MIXED if p_coh > 0.5 else SoilClass.GRAVEL
            law = StrengthLaw.COHESIVE_FRICTIONAL if cls is SoilClass.MIXED else StrengthLaw.FRICTIONAL
            conf = p_grain * max(p_coh, 1 - p_coh)
    else:
        cls = SoilClass.COHESIVE if p_coh > 0.5 else SoilClass.FRICTIONAL
        conf = (1 - p_grain) * max(p_coh, 1 - p_coh)
        if cls is SoilClass.COHESIVE and co.sigma_c_pa < min_sigma_c_pa:
            cls, conf = SoilClass.FRICTIONAL, (1 - p_grain) * 0.5
        law = StrengthLaw.COHESIVE if cls is SoilClass.COHESIVE else StrengthLaw.FRICTIONAL
    return Classification(cls, conf, law, evidence, spikes.count)
