"""Physical bounds of every continuous setting: one table, checked by every source (pure).

The probe, the soil, gravity, the known density, the impact speed and the detector's thresholds
and windows are refused outside these ranges wherever they come from: PARAM_SET, the service's
config file, a probe or soil file, a command-line flag, ``analyze``. The ranges are wide enough for
every real impact penetrometer and planetary body in view (small bodies from about 1e-3 m/s^2) and
narrow enough to refuse what is plainly a typo (a 1e30 kg probe). docs/service.md lists the table
(:func:`markdown_table` writes it; a test keeps the two equal).

The range is closed, [lo, hi]; a setting with ``zero_means_unknown`` also takes exactly 0. Checks
that tie two settings together (a probe's aftbody against its cone) stay with the dataclass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

from onboard.errors import ConfigError


@dataclass(frozen=True, slots=True)
class Bound:
    """The range of one setting: ``field`` as in files and dataclasses, ``param`` its MAVLink
    parameter ("" if none), ``unit`` as printed, [``lo``, ``hi``] in that unit, ``why`` the reason."""

    field: str
    param: str
    unit: str
    lo: float
    hi: float
    why: str
    zero_means_unknown: bool = False

    def contains(self, value: float) -> bool:
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            return False
        return (self.zero_means_unknown and value == 0) or self.lo <= value <= self.hi

    def describe(self) -> str:
        """The range as an error message says it, e.g. ``[0.1, 1000] kg``."""
        unit = f" {self.unit}" if self.unit else ""
        zero = "0 (unknown) or " if self.zero_means_unknown else ""
        return f"{zero}[{self.lo:g}, {self.hi:g}]{unit}"

    def check(self, value: float, where: str | None = None) -> float:
        """``value`` as a float if inside the range; else ConfigError naming ``where`` (default
        the field), the range, why, and the value."""
        if not self.contains(value):
            # %g: a float32 from the wire reads as it was typed (1e+30, not 1.0000000150474662e+30)
            shown = f"{value:g}" if isinstance(value, float) else repr(value)
            raise ConfigError(where or self.field,
                              f"must be within {self.describe()} ({self.why}), got {shown}")
        return float(value)


BOUNDS: tuple[Bound, ...] = (
    # probe
    Bound("mass_kg", "PRB_MASS_KG", "kg", 0.1, 1000.0,
          "hand-held cones to heavy seabed and planetary penetrometers"),
    Bound("diameter_m", "PRB_DIAM_M", "m", 0.005, 1.0, "5 mm needle to a 1 m lander foot"),
    Bound("cone_half_angle_deg", "PRB_CONE_DEG", "deg", 5.0, 85.0,
          "a cone sharper or blunter than this is not the model's conical tip"),
    Bound("aftbody_length_m", "PRB_AFT_LEN_M", "m", 0.0, 10.0,
          "the cylinder behind the cone; it must also exceed Lc tan^2(theta)"),
    Bound("friction_coefficient", "PRB_MU", "", 0.0, 1.5,
          "probe/soil friction: about 0.2-0.6 for steel on soil"),
    Bound("k0", "PRB_K0", "", 0.0, 3.0, "lateral-pressure ratio: about 0.3-1 at rest, passive up to 3"),
    Bound("volume_m3", "", "m^3", 1e-6, 2.0,
          "displaced volume for buoyancy in water (0: the solid cone and aftbody)",
          zero_means_unknown=True),
    Bound("drag_coefficient", "", "", 0.05, 3.0,
          "axial drag on the section in water: streamlined 0.1 to a blunt plate 1.2, drogues more"),
    # body and soil
    Bound("gravity_mps2", "GRAVITY", "m/s^2", 1e-3, 30.0,
          "small bodies (Phobos 6e-3) to Jupiter (24.8)"),
    Bound("rho0_kgm3", "RHO0_KGM3", "kg/m^3", 100.0, 6000.0,
          "fresh snow and fluffy regolith to iron-rich ground", zero_means_unknown=True),
    Bound("rho_f_kgm3", "", "kg/m^3", 100.0, 6000.0, "as rho0: a compacted bulk density"),
    Bound("beta", "", "", 1e-4, 0.9, "compaction 1 - rho0/rho_f: rho_f at most ten times rho0"),
    Bound("sigma_c_pa", "", "Pa", 0.0, 10e6, "cohesion: dry sand 0 to weak rock 10 MPa"),
    Bound("phi_deg", "", "deg", 0.0, 60.0, "soil friction angles stay below about 55 deg"),
    Bound("v0_mps", "", "m/s", 0.1, 100.0, "impact speed: a hand drop to an air-dropped dart"),
    # detector
    Bound("trigger_g", "TRIG_G", "g", 0.2, 1000.0,
          "below 0.2 g handling and noise trigger; no impact of these probes passes 1000 g"),
    Bound("free_fall_trigger_g", "", "g", 0.05, 1000.0, "as trigger_g, above a free-fall level"),
    Bound("rest_tol_g", "REST_TOL_G", "g", 0.01, 5.0, "rest band around +g: above the noise"),
    Bound("rest_window_s", "REST_WIN_S", "s", 0.005, 2.0, "rest that closes an impact"),
    Bound("rest_hold_s", "REST_HOLD_S", "s", 0.0, 5.0, "rest kept after that window, while it lasts"),
    Bound("pre_s", "PRE_S", "s", 0.005, 5.0, "samples kept before the trigger"),
    Bound("max_impact_s", "MAX_IMP_S", "s", 0.05, 60.0, "impacts last ms to a few s"),
    Bound("slow_trigger_g", "", "g", 0.1, 1000.0,
          "a 20 ms window this far above the level arms a slow onset (soft mud under water); 0 off",
          zero_means_unknown=True),
    # field outputs and the board's ranges
    Bound("profile_step_m", "", "m", 1e-3, 0.5, "1 mm to 50 cm: finer than a sample's travel is noise"),
    Bound("n_kt", "", "", 1.0, 50.0, "cone factor: about 10-20 in clays"),
    Bound("range_g", "", "g", 0.5, 10_000.0,
          "an accelerometer's full scale: 2 g tilt-grade to 10 000 g shock sensors"),
)
BY_FIELD = MappingProxyType({b.field: b for b in BOUNDS})
BY_PARAM = MappingProxyType({b.param: b for b in BOUNDS if b.param})


def check(field: str, value: float, where: str | None = None) -> float:
    """:meth:`Bound.check` of the table's ``field``."""
    return BY_FIELD[field].check(value, where)


def markdown_table() -> str:
    """The table as docs/service.md shows it (one row per setting, no trailing newline)."""
    rows = ["| setting | parameter | unit | min | max | why |", "|---|---|---|---|---|---|"]
    for b in BOUNDS:
        lo = f"0 (unknown) or {b.lo:g}" if b.zero_means_unknown else f"{b.lo:g}"
        rows.append(f"| `{b.field}` | {f'`{b.param}`' if b.param else '-'} | {b.unit or '-'} "
                    f"| {lo} | {b.hi:g} | {b.why} |")
    return "\n".join(rows)
