"""Readable text for the ground station: report tables, link status, parameter lines (pure).

Units on screen are the user's, as the report schema (onboard/report_schema.py) gives them: kPa for
sigma_c, MPa for Mr, mm for grains, g for decelerations.
"""

from __future__ import annotations

import math
import struct

from groundstation.station import Addr, PayloadStatus
from onboard.link.dialect import soilprobe as dialect
from onboard.profile import DepthProfile
from onboard.report import SoilReport, fields_shown, report_field
from onboard.report_schema import Display

_LABEL_W, _VALUE_W, _UNIT_W = 19, 9, 6


def format_report(report: SoilReport, system_id: int) -> str:
    """A multi-line table of one soil report: a headline (class, confidence and the report
    schema's headline fields), then one aligned row per field the schema shows at the ground
    station; each with its 90 % interval where present (numbers right-aligned, units in one
    column)."""
    r = report
    conf = report_field("class_confidence")
    head = [f"impact {r.impact_id} (sys {system_id})  {r.soil_class.value} "
            f"({conf.text(r.class_confidence)} {conf.unit})"]  # fmt: skip
    for f in fields_shown(Display.GCS_HEAD):
        item = f"{f.short} {f.text(getattr(r, f.name))} {f.unit}".rstrip()
        interval = f.interval_text(r.intervals)
        head.append(item if interval is None else f"{item} {interval}")
    lines = ["  ".join(head)]
    for f in fields_shown(Display.GCS):
        value = f.text(getattr(r, f.name))
        if f.kind == "float":
            row = f"  {f.spec.label:<{_LABEL_W}}{value:>{_VALUE_W}} {f.unit:<{_UNIT_W}}"
        else:
            row = f"  {f.spec.label:<{_LABEL_W}}{value}"
        interval = f.interval_text(r.intervals)
        if interval is not None:
            row += f"  90 % {interval}"
        lines.append(row.rstrip())
    if r.profile is not None:
        lines.append(format_profile(r.profile))
    return "\n".join(lines)


def format_profile(profile: DepthProfile, max_rows: int = 12) -> str:
    """The depth profile as a small table in kPa: every k-th depth so that at most ``max_rows``
    rows show, the deepest always among them ("-" for a depth the wire lost)."""
    n = profile.size
    if n == 0:
        return "  profile: empty"
    k = max(1, -(-n // max_rows))
    rows = sorted(set(range(k - 1, n, k)) | {n - 1})
    out = [f"  depth profile, step {profile.step_m * 100:g} cm, {n} depths",
           f"  {'depth m':>9} {'q_dyn kPa':>11} {'q_sbc kPa':>11} {'s_u kPa':>11}"]

    def kpa(x: float) -> str:
        return f"{x * 1e-3:11.2f}" if math.isfinite(x) else f"{'-':>11}"

    for i in rows:
        out.append(f"  {profile.depth_m[i]:9.3f} {kpa(profile.q_dyn_pa[i])} "
                   f"{kpa(profile.q_sbc_pa[i])} {kpa(profile.s_u_pa[i])}")
    return "\n".join(out)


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
