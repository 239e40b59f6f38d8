"""The soil report: one type that travels everywhere (analyze --json, the wire, recordings, the GCS)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from enum import StrEnum
from typing import Any

from onboard.profile import DepthProfile
from onboard.report_schema import HEADLINE, NOWHERE, REPORT, Display, ReportField, Summary, describe, spec

#: Where the field outputs show: the ground station's table and the picture (``onboard analyze``
#: prints them with their settings under the report, onboard.cli.campaign_output.field_lines).
FIELD = frozenset({Display.GCS, Display.PICTURE})


class SoilClass(StrEnum):
    FRICTIONAL = "frictional"
    COHESIVE = "cohesive"
    GRAVEL = "gravel"
    MIXED = "mixed"
    UNKNOWN = "unknown"


@dataclass(frozen=True, slots=True)
class SoilReport:
    """Everything the product says about one impact, SI units in the names.

    Optional numbers are ``None`` where they do not apply (grain size of a clay, CBR outside a
    correlation's range). ``intervals`` maps a field name to its 90 % interval [lo, hi].
    Each field's metadata is its row of the report schema (:mod:`onboard.report_schema`).
    """

    # One line per field: its label, SI unit, decimals, display unit and scale, wire name,
    # interval and displays (onboard/report_schema.py). Fields the dialect message does not carry
    # need a default (the ground station builds its report from that message).
    impact_id: int = field(metadata=spec("impact", displays=NOWHERE,
                                         about="counts up from 1 per service run"))
    t_contact_s: float = field(metadata=spec("contact time", "s", 6, displays=NOWHERE, interval=True,
                                             about="sensor time of contact"))
    soil_class: SoilClass = field(metadata=spec("soil class", displays=NOWHERE))
    class_confidence: float = field(metadata=spec(
        "class confidence", "", 0, shown_unit="%", scale=100.0, short="confidence", wire="CLS_CONF",
        displays=NOWHERE, summary=Summary("", 0, "%"), about="0-1"))
    impact_velocity_mps: float = field(metadata=spec(
        "impact velocity", "m/s", 2, short="v", wire="V_IMP", summary=Summary("v", 1), interval=True,
        displays=HEADLINE | {Display.LIST, Display.DEMO}))
    penetration_depth_m: float = field(metadata=spec(
        "penetration depth", "m", 3, short="depth", wire="DEPTH", summary=Summary("z", 3), interval=True,
        displays=HEADLINE | {Display.LIST, Display.DEMO, Display.DEMO_SUMMARY}))
    peak_decel_g: float = field(metadata=spec(
        "peak deceleration", "g", 1, short="peak", wire="PEAK_G",
        displays=HEADLINE | {Display.LIST, Display.DEMO}, about="g = 9.80665 m/s^2"))
    duration_s: float = field(metadata=spec(
        "duration", "s", 1, shown_unit="ms", scale=1e3, wire="DURATION", displays=HEADLINE,
        about="contact to stop"))
    rho0_kgm3: float | None = field(metadata=spec(
        "rho0", "kg/m3", 0, wire="RHO0", interval=True, about="in situ bulk density"))
    rho_f_kgm3: float | None = field(metadata=spec(
        "rho_f", "kg/m3", 0, wire="RHO_F", interval=True, summary=Summary("rf", 0),
        displays=REPORT | {Display.LIST, Display.DEMO, Display.DEMO_SUMMARY},
        about="density of the compacted zone"))
    beta: float | None = field(metadata=spec(
        "beta", "", 4, wire="BETA", interval=True, about="compaction ratio of the model"))
    fractional_density: float | None = field(metadata=spec(
        "fractional density", "", 3, short="frac. density", wire="FRAC_D", interval=True,
        about="rho_f / grain density"))
    sigma_c_pa: float | None = field(metadata=spec(
        "sigma_c", "Pa", 1, shown_unit="kPa", scale=1e-3, wire="SIGMA_C", interval=True,
        summary=Summary("sc", 1, "k"),
        displays=REPORT | {Display.LIST, Display.DEMO, Display.DEMO_SUMMARY},
        about="the model's strength term (a normal stress on the compacted zone)"))
    phi_deg: float | None = field(metadata=spec(
        "phi", "deg", 1, wire="PHI", interval=True, summary=Summary("phi", 1),
        displays=REPORT | {Display.LIST, Display.DEMO, Display.DEMO_SUMMARY},
        about="friction angle"))
    grain_size_mm: float | None = field(metadata=spec(
        "grain size", "mm", 1, short="grain", wire="GRAIN_MM", interval=True,
        displays=REPORT | {Display.DEMO, Display.DEMO_SUMMARY}))
    cbr: float | None = field(metadata=spec(
        "CBR (estimate)", "%", 1, short="CBR", wire="CBR", interval=True, summary=Summary("cbr", 0),
        about="California bearing ratio, a correlation (docs/analysis.md section 6)"))
    resilient_modulus_mpa: float | None = field(metadata=spec(
        "Mr (estimate)", "MPa", 0, short="Mr", wire="MR_MPA", interval=True,
        about="resilient modulus, a correlation (docs/analysis.md section 6)"))
    intervals: dict[str, list[float]] = field(default_factory=dict, metadata=spec(
        "90 % intervals", displays=NOWHERE, about="field name -> [lo, hi], as the field"))
    fit_rms_g: float | None = field(default=None, metadata=spec(
        "fit RMS", "g", 3, wire="FIT_RMS_G", about="RMS residual of the model fit"))
    accel_gain: float | None = field(default=None, metadata=spec(
        "accelerometer gain", "", 4, short="gain", wire="GAIN", interval=True,
        about="the gain the analysis read the samples with, relative to their calibration (1: as"
              " calibrated): the probe file's, or the quiet segments' and the penetration's reading"))
    flags: list[str] = field(default_factory=list, metadata=spec("flags"))
    missing_samples: int = field(default=0, metadata=spec(
        "missing samples", short="missing", about="inside the impact window"))
    model_version: str = field(default="paper-1", metadata=spec("model"))
    layers: list[dict[str, Any]] = field(default_factory=list, metadata=spec(
        "layers", displays=NOWHERE,
        about="a two-layer fit, top first: depth range (m) and soil (SI); top_interval_m the 90 %"
              " range of the layer's top, intervals those of the top layer's soil"))
    # The field outputs (docs/field.md), None until computed (a preliminary report) or where they
    # do not apply; maxima are taken below the cone length.
    q_dyn_max_pa: float | None = field(default=None, metadata=spec(
        "q_dyn max", "Pa", 1, shown_unit="kPa", scale=1e-3, wire="QDYN_MAX", displays=FIELD,
        about="dynamic bearing capacity F_soil / A(z), its maximum"))
    q_sbc_max_pa: float | None = field(default=None, metadata=spec(
        "q_sbc max", "Pa", 1, shown_unit="kPa", scale=1e-3, wire="QSBC_MAX", displays=FIELD,
        about="quasi-static bearing capacity q_dyn / f_SR, its maximum"))
    depth_at_q_sbc_max_m: float | None = field(default=None, metadata=spec(
        "depth of q_sbc max", "m", 3, short="z(q_sbc max)", wire="Z_QSBC_MAX", displays=FIELD))
    s_u_max_pa: float | None = field(default=None, metadata=spec(
        "s_u max", "Pa", 2, shown_unit="kPa", scale=1e-3, wire="SU_MAX", displays=FIELD,
        about="undrained shear strength (q_sbc - sigma_v0) / N_kt, its maximum"))
    relative_density_max_pct: float | None = field(default=None, metadata=spec(
        "Dr max (sand)", "%", 0, short="Dr max", wire="DR_MAX", displays=FIELD,
        about="relative density from the q_sbc profile (Jamiolkowski et al.), its maximum"))
    relative_density_albatal_pct: float | None = field(default=None, metadata=spec(
        "Dr Albatal (sand)", "%", 0, short="Dr Albatal", wire="DR_ALBATAL", displays=FIELD,
        about="relative density from the peak deceleration (Albatal et al.)"))
    q_white_max_pa: float | None = field(default=None, metadata=spec(
        "q static White max", "Pa", 1, shown_unit="kPa", scale=1e-3, short="q White max", wire="QWHITE_MAX",
        displays=FIELD, about="a sand's equivalent static resistance (White et al. 2018), if asked"))
    firmness_factor_per_m: float | None = field(default=None, metadata=spec(
        "firmness factor", "1/m", 2, short="FF", wire="FIRMNESS", displays=FIELD,
        about="a_max / (g t_p v_i) (Mulukutla et al. 2011)"))
    tilt_impact_deg: float | None = field(default=None, metadata=spec(
        "tilt at impact", "deg", 1, short="tilt impact", wire="TILT_IMP", displays=FIELD,
        about="probe axis from the vertical; needs tilt channels"))
    tilt_rest_deg: float | None = field(default=None, metadata=spec(
        "tilt at rest", "deg", 1, wire="TILT_REST", displays=FIELD,
        about="probe axis from the vertical after the stop"))
    profile: DepthProfile | None = field(default=None, metadata=spec(
        "depth profile", displays=NOWHERE,
        about="q_dyn, q_sbc and s_u (Pa) at fixed depth steps (onboard/profile.py)"))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: enums as strings, NaN/inf as None."""
        d = asdict(self)
        d["soil_class"] = self.soil_class.value
        d["profile"] = None if self.profile is None else self.profile.to_dict()
        for k, v in d.items():
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SoilReport:
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown soil report field(s): {', '.join(sorted(unknown))}")
        kw = dict(d)
        kw["soil_class"] = SoilClass(kw["soil_class"])
        kw["intervals"] = {k: [float(a), float(b)] for k, (a, b) in kw.get("intervals", {}).items()}
        kw["flags"] = list(kw.get("flags", []))
        kw["layers"] = [dict(x) for x in kw.get("layers", [])]
        prof = kw.get("profile")
        if isinstance(prof, dict):
            kw["profile"] = DepthProfile.from_dict(prof)
        return cls(**kw)


#: The report schema: every SoilReport field with its spec, in declaration order.
REPORT_FIELDS: tuple[ReportField, ...] = describe(SoilReport)


def report_fields() -> tuple[ReportField, ...]:
    """The report schema (REPORT_FIELDS), looked up when called."""
    return REPORT_FIELDS


def fields_shown(display: Display) -> tuple[ReportField, ...]:
    """The fields ``display`` shows, in declaration order."""
    return tuple(f for f in report_fields() if f.shown_in(display))


def report_field(name: str) -> ReportField:
    """The schema entry of field ``name``; KeyError if there is none."""
    for f in report_fields():
        if f.name == name:
            return f
    raise KeyError(name)
