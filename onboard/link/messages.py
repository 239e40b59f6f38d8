"""Pure mapping between soilprobe's types and MAVLink messages (no I/O, no clock).

Sample batches travel as SOILPROBE_SAMPLE_BATCH (int16 counts, up to 115 per frame); soil reports as
one SOILPROBE_SOIL_REPORT per impact plus NAMED_VALUE_FLOAT/INT and a STATUSTEXT summary that any
stock ground station shows. docs/wire.md is the reference for vendors.
"""

from __future__ import annotations

import logging
import math
import struct
from typing import Any

import numpy as np
from numpy.typing import NDArray

from onboard.errors import LinkError
from onboard.impact import Flag
from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.link.imu import HighresImuAssembler, ImuConfig, highres_imu_to_sample
from onboard.link.profile import msg_profile_chunks, profile_chunk_count, profile_to_msgs
from onboard.report import REPORT_FIELDS, SoilClass, SoilReport, report_fields
from onboard.samples import SampleBatch

__all__ = [
    "MAX_SAMPLES_PER_BATCH", "NAMED_FIELD_INTS", "NAMED_FLOATS", "NAMED_INTS", "HighresImuAssembler",
    "ImuConfig", "batch_to_msg", "highres_imu_to_sample", "msg_profile_chunks", "msg_to_batch",
    "msg_to_report", "profile_to_msgs", "report_summary", "report_to_msg", "report_to_msgs",
    "statustext_msgs",
]  # fmt: skip

log = logging.getLogger(__name__)

#: Length of SOILPROBE_SAMPLE_BATCH.samples (254-byte payload).
MAX_SAMPLES_PER_BATCH = 115
#: STATUSTEXT.text length (bytes) and the most chunks one text may take (chunk_seq is uint8).
STATUSTEXT_LEN = 50
_MAX_CHUNKS = 256

_CLASS_TO_WIRE = {
    SoilClass.UNKNOWN: dialect.SOILPROBE_SOIL_CLASS_UNKNOWN,
    SoilClass.FRICTIONAL: dialect.SOILPROBE_SOIL_CLASS_FRICTIONAL,
    SoilClass.COHESIVE: dialect.SOILPROBE_SOIL_CLASS_COHESIVE,
    SoilClass.GRAVEL: dialect.SOILPROBE_SOIL_CLASS_GRAVEL,
    SoilClass.MIXED: dialect.SOILPROBE_SOIL_CLASS_MIXED,
}
_WIRE_TO_CLASS = {v: k for k, v in _CLASS_TO_WIRE.items()}

_FLAG_BITS = {
    Flag.SATURATED.value: dialect.SOILPROBE_REPORT_FLAGS_SATURATED,
    Flag.SAMPLES_MISSING.value: dialect.SOILPROBE_REPORT_FLAGS_SAMPLES_MISSING,
    Flag.NO_REST.value: dialect.SOILPROBE_REPORT_FLAGS_NO_REST,
    Flag.REBOUND.value: dialect.SOILPROBE_REPORT_FLAGS_REBOUND,
    Flag.FIT_POOR.value: dialect.SOILPROBE_REPORT_FLAGS_FIT_POOR,
    Flag.LOW_CONFIDENCE_CLASS.value: dialect.SOILPROBE_REPORT_FLAGS_LOW_CONFIDENCE_CLASS,
    Flag.DEGRADED.value: dialect.SOILPROBE_REPORT_FLAGS_DEGRADED,
    Flag.MODEL_MISFIT.value: dialect.SOILPROBE_REPORT_FLAGS_MODEL_MISFIT,
    Flag.LAYERED.value: dialect.SOILPROBE_REPORT_FLAGS_LAYERED,
    Flag.PRELIMINARY.value: dialect.SOILPROBE_REPORT_FLAGS_PRELIMINARY,
}
_OTHER_BIT = dialect.SOILPROBE_REPORT_FLAGS_OTHER
_OTHER_FLAG = "other"

# SoilReport field -> wire field, for the optional (None -> NaN) numbers.
_OPTIONAL = {
    "rho0_kgm3": "rho0", "rho_f_kgm3": "rho_f", "beta": "beta",
    "fractional_density": "fractional_density", "sigma_c_pa": "sigma_c", "phi_deg": "phi",
    "grain_size_mm": "grain_size", "cbr": "cbr", "resilient_modulus_mpa": "resilient_modulus",
    "fit_rms_g": "fit_rms_g",
}  # fmt: skip
_REQUIRED = {
    "class_confidence": "class_confidence", "impact_velocity_mps": "impact_velocity",
    "penetration_depth_m": "penetration_depth", "peak_decel_g": "peak_decel_g",
    "duration_s": "duration",
}  # fmt: skip
#: SoilReport field -> wire field of the report's version-2 extension (the field outputs; None -> NaN).
_FIELD_OUTPUTS = {
    "q_dyn_max_pa": "q_dyn_max", "q_sbc_max_pa": "q_sbc_max",
    "depth_at_q_sbc_max_m": "depth_at_q_sbc_max", "s_u_max_pa": "s_u_max",
    "relative_density_max_pct": "relative_density_max",
    "relative_density_albatal_pct": "relative_density_albatal", "q_white_max_pa": "q_white_max",
    "firmness_factor_per_m": "firmness_factor", "tilt_impact_deg": "tilt_impact",
    "tilt_rest_deg": "tilt_rest",
}  # fmt: skip
#: SOILPROBE_SOIL_REPORT.report_version this module sends: 2 carries the field outputs, 3 the
#: intervals of V3_INTERVALS and the gain.
REPORT_VERSION = 3
#: SoilReport.intervals keys carried on the wire since version 1 (as <wire>_lo, <wire>_hi).
INTERVAL_FIELDS = ("rho0_kgm3", "rho_f_kgm3", "beta", "sigma_c_pa", "phi_deg",
                   "fractional_density", "cbr")  # fmt: skip
#: SoilReport.intervals key -> wire prefix (<prefix>_lo, <prefix>_hi) of version 3's extension
#: fields; the contact time's travel relative to t_contact_us (s).
V3_INTERVALS = {
    "impact_velocity_mps": "impact_velocity", "penetration_depth_m": "penetration_depth",
    "t_contact_s": "t_contact", "grain_size_mm": "grain_size",
    "resilient_modulus_mpa": "resilient_modulus", "accel_gain": "accel_gain",
}  # fmt: skip

#: NAMED_VALUE_FLOAT names -> SoilReport field (units: SI as in the field name; see docs/wire.md),
#: from the report schema: every float field with a wire name.
NAMED_FLOATS = {f.spec.wire: f.name for f in REPORT_FIELDS if f.spec.wire and f.kind == "float"}
#: NAMED_VALUE_INT names -> SoilReport field for the schema's int and bool fields with a wire name
#: (sent after NAMED_INTS).
NAMED_FIELD_INTS = {f.spec.wire: f.name for f in REPORT_FIELDS
                    if f.spec.wire and f.kind in ("int", "bool")}  # fmt: skip
#: NAMED_VALUE_INT names (IMPACT first, so a ground station sees which impact follows).
NAMED_INTS = ("IMPACT", "SOIL_CLS", "FLAGS", "MISSING")


def _samples_offset() -> int:
    """Byte offset of ``samples`` in the SOILPROBE_SAMPLE_BATCH payload (fields in wire order)."""
    fmt = dialect.MAVLink_soilprobe_sample_batch_message.unpacker.format
    head, sep, _ = fmt.partition(f"{MAX_SAMPLES_PER_BATCH}h")
    if not sep or not fmt.endswith(sep):
        raise ImportError(f"SOILPROBE_SAMPLE_BATCH: samples are not last on the wire ({fmt})")
    return struct.calcsize(head)


_SAMPLES_OFFSET = _samples_offset()
_INT16_LE = np.dtype("<i2")
_ZEROS = bytes(2 * MAX_SAMPLES_PER_BATCH)


# -- sample batches ------------------------------------------------------------------------------


def batch_to_msg(codec: MavCodec, batch: SampleBatch, sensor_id: int = 0, flags: int = 0) -> Any:
    """SOILPROBE_SAMPLE_BATCH for ``batch`` (1..115 samples; seq sent mod 2**16)."""
    n = int(batch.counts.size)
    if not 1 <= n <= MAX_SAMPLES_PER_BATCH:
        raise LinkError(f"counts: a batch frame holds 1..{MAX_SAMPLES_PER_BATCH} samples, got {n}")
    if batch.t_first_us < 0:
        raise LinkError(f"t_first_us: must be >= 0, got {batch.t_first_us}")
    samples = batch.counts.astype(np.int16, copy=False).tolist()
    samples.extend([0] * (MAX_SAMPLES_PER_BATCH - n))
    return codec.mav.soilprobe_sample_batch_encode(
        int(batch.t_first_us), int(batch.seq) % 65536, sensor_id, flags, n,
        float(batch.rate_hz), float(batch.scale_mps2), samples,
    )  # fmt: skip


def _counts(msg: Any, n: int) -> NDArray[np.int16]:
    """The first ``n`` samples of a batch message, read from the received frame's bytes
    (pymavlink has checked its CRC; MAVLink 2 cut the payload's trailing zero bytes, which are put
    back); a message that was not received (encoded here) has only the decoded list."""
    buf = getattr(msg, "_msgbuf", None)
    if not buf or buf[0] != dialect.PROTOCOL_MARKER_V2:
        return np.asarray(msg.samples[:n], dtype=np.int16)
    start = dialect.HEADER_LEN_V2 + _SAMPLES_OFFSET
    missing = _SAMPLES_OFFSET + 2 * n - buf[1]  # buf[1]: the payload length on the wire
    if missing <= 0:
        return np.frombuffer(buf, _INT16_LE, n, start)
    # Cut bytes: read on past the payload (into the CRC) or past the frame, then zero them.
    size = 2 * n
    chunk = buf[start : start + size]
    if missing <= 2 and len(chunk) == size:  # the usual cut: the last sample is small
        chunk[-1] = 0
        if missing == 2:
            chunk[-2] = 0
    else:
        chunk.extend(_ZEROS[: size - len(chunk)])
        cut = min(missing, size)
        chunk[size - cut :] = _ZEROS[:cut]
    return np.frombuffer(chunk, _INT16_LE)


def msg_to_batch(msg: Any, recv_time_s: float, system_id: int) -> SampleBatch:
    """SampleBatch of a SOILPROBE_SAMPLE_BATCH; LinkError if its count, rate or scale is invalid."""
    n = int(msg.count)
    if not 1 <= n <= MAX_SAMPLES_PER_BATCH:
        raise LinkError(f"SOILPROBE_SAMPLE_BATCH.count: must be 1..{MAX_SAMPLES_PER_BATCH}, got {n}")
    rate, scale = float(msg.rate), float(msg.scale)
    if not (math.isfinite(rate) and rate > 0):
        raise LinkError(f"SOILPROBE_SAMPLE_BATCH.rate: must be > 0 Hz, got {rate}")
    if not (math.isfinite(scale) and scale != 0):
        raise LinkError(f"SOILPROBE_SAMPLE_BATCH.scale: must be finite and non-zero, got {scale}")
    return SampleBatch(msg.time_usec, msg.seq, rate, scale, _counts(msg, n), recv_time_s, system_id,
                       int(msg.sensor_id))


# -- soil reports --------------------------------------------------------------------------------


def _nan(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _opt(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


def _flag_bits(flags: list[str]) -> int:
    bits = 0
    for f in flags:
        bits |= _FLAG_BITS.get(f, _OTHER_BIT)
    return bits


def _bits_to_flags(bits: int) -> list[str]:
    out = [name for name, bit in _FLAG_BITS.items() if bits & bit]
    if bits & _OTHER_BIT:
        out.append(_OTHER_FLAG)
    return out


def report_to_msg(codec: MavCodec, report: SoilReport) -> Any:
    """The SOILPROBE_SOIL_REPORT of one impact (all its fields in one frame)."""
    t = report.t_contact_s
    if not (math.isfinite(t) and t >= 0):
        raise LinkError(f"t_contact_s: must be finite and >= 0 to go on the wire, got {t}")
    version = report.model_version.encode("ascii", "replace")
    if len(version) > 16:
        log.warning("model_version %r cut to 16 characters on the wire", report.model_version)
    kw: dict[str, Any] = {w: _nan(getattr(report, f)) for f, w in {**_OPTIONAL, **_REQUIRED}.items()}
    for f in INTERVAL_FIELDS:
        lo, hi = report.intervals.get(f, (math.nan, math.nan))
        kw[f"{_OPTIONAL[f]}_lo"], kw[f"{_OPTIONAL[f]}_hi"] = float(lo), float(hi)
    kw.update({w: _nan(getattr(report, f)) for f, w in _FIELD_OUTPUTS.items()})
    t_wire = round(t * 1e6)
    for f, w in V3_INTERVALS.items():
        lo, hi = report.intervals.get(f, (math.nan, math.nan))
        if f == "t_contact_s":  # float32 keeps an offset to the us, not a time of day
            lo, hi = lo - t_wire * 1e-6, hi - t_wire * 1e-6
        kw[f"{w}_lo"], kw[f"{w}_hi"] = float(lo), float(hi)
    kw["accel_gain"] = _nan(report.accel_gain)
    return codec.mav.soilprobe_soil_report_encode(
        impact_id=int(report.impact_id) % 2**32,
        t_contact_us=t_wire,
        soil_class=_CLASS_TO_WIRE[report.soil_class],
        flags=_flag_bits(report.flags),
        missing_samples=min(int(report.missing_samples), 2**32 - 1),
        model_version=version[:16],
        report_version=REPORT_VERSION,
        profile_chunks=profile_chunk_count(report.profile),
        **kw,
    )


def msg_to_report(msg: Any) -> SoilReport:
    """The SoilReport carried by a SOILPROBE_SOIL_REPORT (float32 precision, NaN -> None)."""
    intervals: dict[str, list[float]] = {}
    for f in INTERVAL_FIELDS:
        lo, hi = float(getattr(msg, f"{_OPTIONAL[f]}_lo")), float(getattr(msg, f"{_OPTIONAL[f]}_hi"))
        if not (math.isnan(lo) or math.isnan(hi)):
            intervals[f] = [lo, hi]
    version = msg.model_version
    if isinstance(version, bytes):
        version = version.decode("ascii", "replace")
    numbers: dict[str, Any] = {f: float(getattr(msg, w)) for f, w in _REQUIRED.items()}
    numbers.update({f: _opt(float(getattr(msg, w))) for f, w in _OPTIONAL.items()})
    version_n = int(getattr(msg, "report_version", 0))
    if version_n >= 2:  # a version-1 sender: the outputs are unknown
        numbers.update({f: _opt(float(getattr(msg, w))) for f, w in _FIELD_OUTPUTS.items()})
    t_contact_s = int(msg.t_contact_us) * 1e-6
    if version_n >= 3:  # an older sender's zeros here are not intervals
        numbers["accel_gain"] = _opt(float(msg.accel_gain))
        for f, w in V3_INTERVALS.items():
            lo, hi = float(getattr(msg, f"{w}_lo")), float(getattr(msg, f"{w}_hi"))
            if not (math.isnan(lo) or math.isnan(hi)):
                at = t_contact_s if f == "t_contact_s" else 0.0
                intervals[f] = [at + lo, at + hi]
    return SoilReport(
        impact_id=int(msg.impact_id),
        t_contact_s=t_contact_s,
        soil_class=_WIRE_TO_CLASS.get(int(msg.soil_class), SoilClass.UNKNOWN),
        intervals=intervals,
        flags=_bits_to_flags(int(msg.flags)),
        missing_samples=int(msg.missing_samples),
        model_version=str(version),
        **numbers,
    )


def report_summary(report: SoilReport) -> str:
    """One line for STATUSTEXT, e.g. ``SOIL#3 frictional 87% v12.3 z0.290 rf1650 sc12.0k phi34.0``:
    the report schema's summarised fields in display units (v m/s, z m, rf kg/m^3, sc kPa, phi deg,
    cbr %); unknown quantities are left out; flags last."""
    parts = [f"SOIL#{report.impact_id} {report.soil_class.value}"]
    for f in report_fields():
        text = f.summary_text(getattr(report, f.name))
        if text is not None:
            parts.append(text)
    if report.flags:
        parts.append("!" + ",".join(report.flags))
    return " ".join(parts)


def statustext_msgs(codec: MavCodec, text: str, severity: int) -> list[Any]:
    """STATUSTEXT frames for ``text``: one frame (id 0) up to 50 bytes, else 50-byte chunks sharing
    a new id with chunk_seq 0, 1, ...; a text filling its last chunk exactly gets an empty chunk
    after it (the end marker). Non-ASCII is replaced by '?'; beyond 256 chunks is cut."""
    data = text.encode("ascii", "replace")
    if len(data) <= STATUSTEXT_LEN:
        return [codec.mav.statustext_encode(severity, data, 0, 0)]
    chunks = [data[i : i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN:
        chunks.append(b"")
    if len(chunks) > _MAX_CHUNKS:
        log.warning("STATUSTEXT of %d bytes cut to %d chunks", len(data), _MAX_CHUNKS)
        chunks = chunks[: _MAX_CHUNKS - 1] + [b""]
    text_id = codec.next_statustext_id()
    return [codec.mav.statustext_encode(severity, c, text_id, i) for i, c in enumerate(chunks)]


def report_to_msgs(codec: MavCodec, report: SoilReport) -> list[Any]:
    """Everything sent to the ground for one impact, in this order: SOILPROBE_SOIL_REPORT, its
    SOILPROBE_DEPTH_PROFILE frames (if it has a profile), NAMED_VALUE_INT (IMPACT, SOIL_CLS,
    FLAGS, MISSING, then NAMED_FIELD_INTS), NAMED_VALUE_FLOAT
    for every finite quantity of NAMED_FLOATS, and the STATUSTEXT summary (INFO; WARNING if
    flagged).

    time_boot_ms of the named values is the contact time in sensor ms (mod 2**32), the same for
    all of one impact, so a ground station can group them.
    """
    msgs = [report_to_msg(codec, report), *profile_to_msgs(codec, report.impact_id, report.profile)]
    t_ms = round(report.t_contact_s * 1e3) % 2**32
    ints = (
        report.impact_id % 2**31, _CLASS_TO_WIRE[report.soil_class],
        _flag_bits(report.flags) - (2**32 if report.flags and _flag_bits(report.flags) >= 2**31 else 0),
        min(report.missing_samples, 2**31 - 1),
    )  # fmt: skip
    for name, value in zip(NAMED_INTS, ints, strict=True):
        msgs.append(codec.mav.named_value_int_encode(t_ms, name.encode(), int(value)))
    for name, field in NAMED_FIELD_INTS.items():
        value = getattr(report, field)
        if value is not None:
            msgs.append(codec.mav.named_value_int_encode(t_ms, name.encode(), int(value)))
    for name, field in NAMED_FLOATS.items():
        value = getattr(report, field)
        if value is not None and math.isfinite(value):
            msgs.append(codec.mav.named_value_float_encode(t_ms, name.encode(), float(value)))
    severity = dialect.MAV_SEVERITY_WARNING if report.flags else dialect.MAV_SEVERITY_INFO
    msgs += statustext_msgs(codec, report_summary(report), severity)
    return msgs
