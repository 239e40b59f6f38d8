"""What ``onboard analyze`` writes for a campaign: the impact dicts of ``--json``, the ``--table``
CSV (one row per impact, the numbers the field reads, kPa where the field reads kPa) and its JSON
lines, and the field lines under each text report."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from onboard.errors import SoilprobeError

#: report fields in the table, in this order
REPORT_COLUMNS = ("impact_id", "t_contact_s", "soil_class", "class_confidence", "impact_velocity_mps",
                  "penetration_depth_m", "peak_decel_g", "duration_s", "rho0_kgm3", "rho_f_kgm3",
                  "beta", "sigma_c_pa", "phi_deg", "grain_size_mm", "cbr", "resilient_modulus_mpa",
                  "fit_rms_g", "accel_gain", "missing_samples")
#: field columns: name, (section, key), factor
FIELD_COLUMNS = (
    ("q_dyn_max_kpa", ("field", "q_dyn_max_pa"), 1e-3),
    ("q_sbc_max_kpa", ("field", "q_sbc_max_pa"), 1e-3),
    ("depth_at_q_sbc_max_m", ("field", "depth_at_q_sbc_max_m"), 1.0),
    ("s_u_max_kpa", ("field", "s_u_max_pa"), 1e-3),
    ("relative_density_max_pct", ("field", "relative_density_max_pct"), 1.0),
    ("relative_density_albatal_pct", ("field", "relative_density_albatal_pct"), 1.0),
    ("q_white_max_kpa", ("field", "q_white_max_pa"), 1e-3),
    ("firmness_factor_per_m", ("field", "firmness_factor_per_m"), 1.0),
    ("tilt_impact_deg", ("tilt", "impact_deg"), 1.0),
    ("tilt_rest_deg", ("tilt", "rest_deg"), 1.0),
    ("pore_excess_max_kpa", ("pore", "excess_max_kpa"), 1.0),
)
COLUMNS = ("source_file", *REPORT_COLUMNS, *(c[0] for c in FIELD_COLUMNS),
           "medium", "tilted", "flags", "notes")


def impact_json(imp: dict[str, Any]) -> dict[str, Any]:
    """The ``--json`` form of one impact: the report's fields, then source_file, log, field,
    profile, tilt, pore and notes beside them."""
    return {**imp["report"], **{k: v for k, v in imp.items() if k != "report"}}


def _get(imp: dict[str, Any], section: str, key: str) -> Any:
    sec = imp.get(section)
    return sec.get(key) if isinstance(sec, dict) else None


def _cell(v: Any, factor: float = 1.0) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, float):
        return f"{v * factor:.6g}"
    return str(v)


def table_row(imp: dict[str, Any]) -> list[str]:
    rep = imp["report"]
    tilt = imp.get("tilt")
    row = [imp["source_file"], *(_cell(rep.get(c)) for c in REPORT_COLUMNS)]
    row += [_cell(_get(imp, sec, key), k) for _, (sec, key), k in FIELD_COLUMNS]
    row += [_cell(_get(imp, "field", "medium")),
            "" if tilt is None else ("yes" if tilt.get("flagged") else "no"),
            ";".join(rep.get("flags", [])), "; ".join(imp.get("notes", []))]
    return row


def write_table(path: str | Path, impacts: Sequence[dict[str, Any]]) -> Path:
    """FILE.csv (one row per impact) and FILE.jsonl beside it (one impact_json per line).
    Returns the JSON-lines path."""
    p = Path(path)
    lines = p.with_suffix(".jsonl")
    try:
        with open(p, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS)
            for imp in impacts:
                w.writerow(table_row(imp))
        with open(lines, "w") as f:
            for imp in impacts:
                f.write(json.dumps(impact_json(imp)) + "\n")
    except OSError as e:
        raise SoilprobeError(f"--table: cannot write {p} ({e.strerror})") from None
    return lines


def _fmt(v: Any, factor: float, digits: int) -> str:
    return "-" if v is None else f"{v * factor:.{digits}f}"


def field_lines(imp: dict[str, Any]) -> str:
    """The field outputs under an impact's text report."""
    out: list[str] = []
    f = imp.get("field")
    if f is not None:
        sr = f["strain_rate"]
        out.append(f"  {'q_dyn max':20s} {_fmt(f['q_dyn_max_pa'], 1e-3, 2)} kPa")
        out.append(f"  {'q_sbc max':20s} {_fmt(f['q_sbc_max_pa'], 1e-3, 2)} kPa at "
                   f"{_fmt(f['depth_at_q_sbc_max_m'], 1.0, 3)} m ({sr['law']} law, k {sr['k']:g}, "
                   f"v_ref {sr['v_ref_mps']:g} m/s)")
        out.append(f"  {'s_u max':20s} {_fmt(f['s_u_max_pa'], 1e-3, 2)} kPa (N_kt {f['n_kt']:g})")
        dr_j, dr_a = f["relative_density_max_pct"], f["relative_density_albatal_pct"]
        out.append(f"  {'Dr (sand)':20s} {_fmt(dr_j, 1.0, 0)} % profile max (Jamiolkowski), "
                   f"{_fmt(dr_a, 1.0, 0)} % from the peak (Albatal)")
        if f.get("q_white_max_pa") is not None:
            out.append(f"  {'q static (White)':20s} {_fmt(f['q_white_max_pa'], 1e-3, 2)} kPa max")
        out.append(f"  {'firmness factor':20s} {_fmt(f['firmness_factor_per_m'], 1.0, 2)} 1/m")
        out.append(f"  {'medium':20s} {f['medium']} ({f['descent']} descent)")
        mk = f.get("maker")
        if mk is not None and mk.get("impact_velocity_mps") is not None:
            out.append(f"  {'maker window':20s} {_fmt(mk['impact_velocity_mps'], 1.0, 2)} m/s, "
                       f"{_fmt(mk['penetration_depth_m'], 1.0, 3)} m (ours / maker: v "
                       f"{_fmt(mk['velocity_ratio'], 1.0, 3)}, z {_fmt(mk['depth_ratio'], 1.0, 3)})")
    t = imp.get("tilt")
    if t is not None:
        out.append(f"  {'tilt':20s} {_fmt(t['impact_deg'], 1.0, 1)} deg at impact ({t['impact_from']}), "
                   f"{_fmt(t['rest_deg'], 1.0, 1)} deg at rest"
                   + (f"  TILTED (> {t['limit_deg']:g} deg)" if t["flagged"] else ""))
    p = imp.get("pore")
    if p is not None:
        out.append(f"  {'pore pressure':20s} {_fmt(p['before_contact_kpa'], 1.0, 1)} kPa before contact, "
                   f"excess {_fmt(p['excess_max_kpa'], 1.0, 1)} kPa")
    for n in imp.get("notes", []):
        out.append(f"  note: {n}")
    return "\n".join(out)
