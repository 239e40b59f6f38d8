"""Readable text for the ground station: report tables, link status, parameter lines (pure).

Units on screen are the user's: kPa for sigma_c, MPa for Mr, mm for grains, g for decelerations.
"""

from __future__ import annotations

import math
import struct

from groundstation.station import Addr, PayloadStatus
from onboard.link.dialect import soilprobe as dialect
from onboard.report import SoilReport

#: Table rows: label, SoilReport field, unit shown, factor from SI, format.
_ROWS = (
    ("rho0", "rho0_kgm3", "kg/m3", 1.0, ".0f"),
    ("rho_f", "rho_f_kgm3", "kg/m3", 1.0, ".0f"),
    ("beta", "beta", "", 1.0, ".4f"),
    ("fractional density", "fractional_density", "", 1.0, ".3f"),
    ("sigma_c", "sigma_c_pa", "kPa", 1e-3, ".2f"),
    ("phi", "phi_deg", "deg", 1.0, ".1f"),
    ("grain size", "grain_size_mm", "mm", 1.0, ".1f"),
    ("CBR", "cbr", "%", 1.0, ".1f"),
    ("Mr", "resilient_modulus_mpa", "MPa", 1.0, ".1f"),
    ("fit RMS", "fit_rms_g", "g", 1.0, ".2f"),
)
_LABEL_W, _VALUE_W, _UNIT_W = 19, 9, 6


def _num(x: float | None, spec: str, factor: float = 1.0) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return format(x * factor, spec)


def format_report(report: SoilReport, system_id: int) -> str:
    """A multi-line table of one soil report: a headline, then one aligned row per quantity with
    its 90 % interval where present, then flags, missing samples and model version."""
    r = report
    head = (
        f"impact {r.impact_id} (sys {system_id})  {r.soil_class.value} "
        f"({_num(r.class_confidence, '.2f')})  v {_num(r.impact_velocity_mps, '.2f')} m/s  "
        f"depth {_num(r.penetration_depth_m, '.3f')} m  peak {_num(r.peak_decel_g, '.1f')} g  "
        f"duration {_num(r.duration_s * 1e3 if math.isfinite(r.duration_s) else None, '.1f')} ms"
    )
    lines = [head]
    for label, name, unit, factor, spec in _ROWS:
        value = _num(getattr(r, name), spec, factor)
        row = f"  {label:<{_LABEL_W}}{value:>{_VALUE_W}} {unit:<{_UNIT_W}}"
        interval = r.intervals.get(name)
        if interval is not None and len(interval) == 2:
            lo, hi = (_num(x, spec, factor) for x in interval)
            row += f"  90 % [{lo}, {hi}]"
        lines.append(row.rstrip())
    lines.append(f"  {'flags':<{_LABEL_W}}{', '.join(r.flags) if r.flags else 'none'}")
    if r.missing_samples:
        lines.append(f"  {'missing samples':<{_LABEL_W}}{r.missing_samples}")
    lines.append(f"  {'model':<{_LABEL_W}}{r.model_version}")
    return "\n".join(lines)


def _addr(addr: Addr | None) -> str:
    return "?" if addr is None else f"{addr[0]}:{addr[1]}"


def format_status(s: PayloadStatus) -> str:
    """One line of link status, e.g. ``sys 1 127.0.0.1:40000  ok  heartbeat 0.4 s ago (ACTIVE)
    12.0 frames/s  loss 0.0 % (0 lost)  probe 10000 samples/s, 0 lost, 0 frames dropped
    reports 2``."""
    if s.heartbeat_age_s is None:
        hb = "no heartbeat"
    else:
        hb = f"heartbeat {s.heartbeat_age_s:.1f} s ago ({s.state or '?'})"
    probe = "probe ? samples/s" if s.samples_per_s is None else f"probe {s.samples_per_s} samples/s"
    if s.probe_samples_lost is not None:
        probe += f", {s.probe_samples_lost} lost"
    if s.frames_dropped is not None:
        probe += f", {s.frames_dropped} frames dropped"
    return (
        f"sys {s.system_id} {_addr(s.addr)}  {'ok' if s.link_ok else 'LOST'}  {hb}  "
        f"{s.frames_per_s:.1f} frames/s  loss {100.0 * s.loss_fraction:.1f} % "
        f"({s.lost_frames} lost of {s.frames + s.lost_frames})  {probe}  reports {s.reports}"
    )


def format_text(system_id: int, text: str, complete: bool = True) -> str:
    """A payload's STATUSTEXT: ``[sys N] TEXT`` (``...`` marks a text whose end never came)."""
    return f"[sys {system_id}] {text}{'' if complete else '...'}"


def is_int_type(param_type: int) -> bool:
    return param_type not in (dialect.MAV_PARAM_TYPE_REAL32, dialect.MAV_PARAM_TYPE_REAL64)


def format_value(value: float, param_type: int = dialect.MAV_PARAM_TYPE_REAL32) -> str:
    """A parameter value: whole numbers for integer types, else float32's shortest digits."""
    if not math.isfinite(value):
        return str(value)
    if is_int_type(param_type):
        return str(int(value))
    return format(same_float32(value), ".7g")


def same_float32(x: float) -> float:
    """``x`` rounded to float32, as it travels in PARAM_SET/PARAM_VALUE."""
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


def format_param_set(name: str, requested: float, in_force: float | None, param_type: int) -> str:
    """``NAME = V (ok)``, ``NAME refused, still V`` or ``NAME: no answer``."""
    if in_force is None:
        return f"{name}: no answer"
    if param_taken(requested, in_force, param_type):
        return f"{name} = {format_value(in_force, param_type)} (ok)"
    return f"{name} refused, still {format_value(in_force, param_type)}"


def param_taken(requested: float, in_force: float, param_type: int) -> bool:
    """True if the value in force is the requested one (as it travels: float32 or integer)."""
    if is_int_type(param_type):
        return float(requested) == float(in_force)
    return same_float32(requested) == same_float32(in_force)


def format_params(params: list[tuple[str, float, int]]) -> str:
    """Aligned ``NAME  value`` lines for (name, value, param_type) triples."""
    width = max((len(n) for n, _, _ in params), default=0)
    return "\n".join(f"{n:<{width}}  {format_value(v, t)}" for n, v, t in params)


def result_name(result: int | None) -> str:
    """MAV_RESULT name without its prefix (``ACCEPTED``), or ``no answer``."""
    if result is None:
        return "no answer"
    entry = dialect.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry is not None else str(result)


def format_drop(preset: str, index: int, system_id: int, result: int | None) -> str:
    """``drop cohesive (preset 1) on sys 1: ACCEPTED``."""
    return f"drop {preset} (preset {index}) on sys {system_id}: {result_name(result)}"
