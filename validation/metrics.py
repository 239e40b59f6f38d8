"""Scoring of analysis results against the truths of the committed set (issue 10 items 4-5).

Pure: dicts in, dicts out. ``results`` rows are {"id", "subset", "unknown": report dict or None,
"given": report dict or None} (the analysis with rho0 unknown, and with rho0 given as the truth);
report dicts are SoilReport.to_dict(). ``truths`` maps id -> truth dict (NNN.json).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

CLASSES = ("frictional", "cohesive", "gravel", "mixed")
#: interval name in SoilReport.intervals -> (truth key, which truths it applies to)
COVERED: dict[str, tuple[str, str]] = {
    "impact_velocity_mps": ("v0_mps", "all"), "penetration_depth_m": ("depth_m", "all"),
    "rho0_kgm3": ("rho0_kgm3", "all"), "rho_f_kgm3": ("rho_f_kgm3", "all"),
    "beta": ("beta", "all"), "sigma_c_pa": ("sigma_c_pa", "cohesive_matrix"),
    "phi_deg": ("phi_deg", "frictional_matrix"), "grain_size_mm": ("grain_d_mm", "grainy"),
}
#: targets: name -> (limit, "<=" or ">="); item 4 (main) and item 5 (perturbed constants)
TARGETS = {
    "main": {"class_accuracy": (0.95, ">="), "v_rel": (0.005, "<="), "depth_rel": (0.005, "<="),
             "rho_f_rel_unknown": (0.10, "<="), "rho_f_rel_given": (0.02, "<="),
             "sigma_c_rel": (0.10, "<="), "phi_abs_deg": (2.0, "<="), "grain_rel": (0.15, "<=")},
    "perturbed": {"class_accuracy": (0.90, ">="), "v_rel": (0.01, "<="), "depth_rel": (0.01, "<="),
                  "rho_f_rel_unknown": (0.20, "<="), "sigma_c_rel": (0.20, "<="),
                  "phi_abs_deg": (5.0, "<=")},
    # issue 12 item 4: drops through water (validation/water_set); the soil's figures are shown
    # in the table but the targets are the kinematics and the class
    "water": {"class_accuracy": (0.95, ">="), "v_rel": (0.02, "<="), "depth_rel": (0.02, "<=")},
    # issue 10 item 6: the sensor envelope's edges (validation/stress_set; the gain off by 1-2 %)
    "stress": {"v_rel": (0.01, "<="), "depth_rel": (0.01, "<="),
               "contact_within_tol": (0.95, ">=")},
}
COVERAGE_RANGE = (0.80, 0.98)


def _num(x: Any) -> float:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else math.nan


def _truth_value(t: Mapping[str, Any], key: str) -> float:
    if key == "grain_d_mm":
        return _num(t["grain"]["d_mm"]) if t.get("grain") else math.nan
    return _num(t.get(key))


def _applies(t: Mapping[str, Any], which: str) -> bool:
    if which == "all":
        return True
    if which == "cohesive_matrix":
        return t.get("matrix_class") == "cohesive" and t.get("soil_class") in CLASSES
    if which == "frictional_matrix":
        return t.get("matrix_class") == "frictional" and t.get("soil_class") in CLASSES
    return t.get("soil_class") in ("gravel", "mixed")


def _rel(rep: Mapping[str, Any] | None, field: str, truth: float) -> float:
    """|reported - truth| / truth; inf where the analysis gave nothing."""
    val = _num(rep.get(field)) if rep else math.nan
    return abs(val - truth) / abs(truth) if math.isfinite(val) else math.inf


def _median(xs: Sequence[float]) -> float:
    return float(np.median(xs)) if len(xs) else math.nan


def _covered(rep: Mapping[str, Any] | None, name: str, truth: float) -> bool:
    iv = (rep or {}).get("intervals") or {}
    if name not in iv or not math.isfinite(truth):
        return False
    lo, hi = iv[name]
    return bool(lo <= truth <= hi)


def score(results: Sequence[Mapping[str, Any]], truths: Mapping[str, Mapping[str, Any]]
          ) -> dict[str, Any]:
    """Medians of the errors, class accuracy, contact location and pooled 90 % coverage.

    Errors are relative (|x - truth| / truth) except phi (degrees, absolute); a missing value
    counts as an infinite error, a missing interval as a miss. Class accuracy counts only truths of
    the four classes (a layered ground has no single class)."""
    rows = [(r, truths[str(r["id"])]) for r in results]
    out: dict[str, Any] = {"n": len(rows)}
    cls = [(r.get("unknown") or {}).get("soil_class") == t["soil_class"]
           for r, t in rows if t["soil_class"] in CLASSES]
    out["class_accuracy"] = float(np.mean(cls)) if cls else math.nan
    out["class_confusion"] = _confusion(rows)
    out["v_rel"] = _median([_rel(r.get("unknown"), "impact_velocity_mps", t["v0_mps"]) for r, t in rows])
    out["depth_rel"] = _median([_rel(r.get("unknown"), "penetration_depth_m", t["depth_m"])
                                for r, t in rows])
    plain = [(r, t) for r, t in rows if t["soil_class"] in ("frictional", "cohesive")]
    for mode in ("unknown", "given"):
        out[f"rho_f_rel_{mode}"] = _median([_rel(r.get(mode), "rho_f_kgm3", t["rho_f_kgm3"])
                                            for r, t in plain])
    out["rho0_rel_unknown"] = _median([_rel(r.get("unknown"), "rho0_kgm3", t["rho0_kgm3"])
                                       for r, t in plain])
    out["beta_rel_unknown"] = _median([_rel(r.get("unknown"), "beta", t["beta"]) for r, t in plain])
    clay = [(r, t) for r, t in rows if t["soil_class"] == "cohesive"]
    out["sigma_c_rel"] = _median([_rel(r.get("unknown"), "sigma_c_pa", t["sigma_c_pa"]) for r, t in clay])
    sand = [(r, t) for r, t in rows if t["soil_class"] == "frictional"]
    out["phi_abs_deg"] = _median([abs(_num((r.get("unknown") or {}).get("phi_deg")) - t["phi_deg"])
                                  if math.isfinite(_num((r.get("unknown") or {}).get("phi_deg")))
                                  else math.inf for r, t in sand])
    gravel = [(r, t) for r, t in rows if t["soil_class"] == "gravel"]
    out["grain_rel"] = _median([_rel(r.get("unknown"), "grain_size_mm", t["grain"]["d_mm"])
                                for r, t in gravel])
    ok_contact, in_iv, width = [], [], []
    for r, t in rows:
        rep = r.get("unknown") or {}
        tc = _num(rep.get("t_contact_s"))
        tol = max(1e-4, 2.0 / t["sensor"]["fs_hz"])
        ok_contact.append(math.isfinite(tc) and abs(tc - t["t_contact_s"]) <= tol)
        iv = (rep.get("intervals") or {}).get("t_contact_s")
        lo, hi = (_num(iv[0]), _num(iv[1])) if iv else (math.nan, math.nan)
        in_iv.append(lo <= t["t_contact_s"] <= hi)  # a missing interval is a miss
        width.append((hi - lo) / tol if math.isfinite(hi - lo) else math.inf)
    out["contact_within_tol"] = float(np.mean(ok_contact)) if ok_contact else math.nan
    # the contact's own 90 % interval: its share of the truths, and its width in tolerances
    out["contact_interval_coverage"] = float(np.mean(in_iv)) if in_iv else math.nan
    out["contact_interval_width_tol"] = _median(width)
    out["coverage"] = {mode: _coverage(rows, mode) for mode in ("unknown", "given")}
    return out


def _confusion(rows: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]]) -> dict[str, dict[str, int]]:
    conf: dict[str, dict[str, int]] = {}
    for r, t in rows:
        got = str((r.get("unknown") or {}).get("soil_class", "none"))
        row = conf.setdefault(str(t["soil_class"]), {})
        row[got] = row.get(got, 0) + 1
    return conf


def _coverage(rows: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]], mode: str
              ) -> dict[str, Any]:
    """Per interval name: share of applicable truths inside it, how many applied, how many had an
    interval at all; and the pooled share over every (drop, name) pair."""
    per: dict[str, Any] = {}
    hits = total = 0
    for name, (key, which) in COVERED.items():
        if mode == "given" and name == "rho0_kgm3":
            continue  # given exactly
        app = [(r.get(mode), _truth_value(t, key)) for r, t in rows if _applies(t, which)]
        app = [(rep, tv) for rep, tv in app if math.isfinite(tv)]
        cov = [_covered(rep, name, tv) for rep, tv in app]
        have = sum(1 for rep, _ in app if name in ((rep or {}).get("intervals") or {}))
        per[name] = {"coverage": float(np.mean(cov)) if cov else math.nan, "n": len(cov),
                     "with_interval": have}
        hits += sum(cov)
        total += len(cov)
    per["pooled"] = {"coverage": hits / total if total else math.nan, "n": total}
    return per


def passes(s: Mapping[str, Any], targets: str = "main") -> dict[str, bool]:
    """Each target of item 4 (``main``) or 5 (``perturbed``), and the pooled coverage range."""
    res = {}
    for name, (lim, op) in TARGETS[targets].items():
        v = s.get(name, math.nan)
        res[name] = bool(v >= lim) if op == ">=" else bool(v <= lim)
    cov = s["coverage"]["unknown"]["pooled"]["coverage"]
    res["coverage_pooled"] = bool(COVERAGE_RANGE[0] <= cov <= COVERAGE_RANGE[1])
    return res
