"""Which reader a trace file needs (by ``--format`` or its extension), and the one call that turns a
file into the axial trace the analysis takes, with what the file says besides (tilt, pore pressure,
lost rows, the ranges stitched)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.stitch import RangeChannel, StitchConfig, stitch
from onboard.errors import LogFormatError
from onboard.formats.bluedrop import read_log
from onboard.formats.calibration import Calibration, apply_calibration
from onboard.tracefile import CsvColumns, csv_ranges, read_ranges_csv, read_trace_csv
from onboard.units import G0_MPS2

FloatArray = NDArray[np.float64]

#: format name -> file extensions it is chosen for
FORMATS: dict[str, tuple[str, ...]] = {"csv": (".csv",), "bluedrop": (".bin",)}


def format_of(path: str | Path, explicit: str | None = None) -> str:
    """The format of ``path``: ``explicit`` if given, else from the extension. LogFormatError if
    neither tells."""
    if explicit is not None:
        if explicit not in FORMATS:
            raise LogFormatError(f"unknown format {explicit!r} (known: {', '.join(FORMATS)})")
        return explicit
    ext = Path(path).suffix.lower()
    for name, exts in FORMATS.items():
        if ext in exts:
            return name
    raise LogFormatError(f"{path}: cannot tell the format from the extension {ext or '(none)'!r}; "
                         f"give --format ({', '.join(FORMATS)})")


def known_extensions(fmt: str | None = None) -> tuple[str, ...]:
    """Extensions a folder is searched for (one format's, or every format's)."""
    if fmt is not None:
        return FORMATS[fmt]
    return tuple(e for exts in FORMATS.values() for e in exts)


@dataclass(frozen=True, slots=True)
class LoadedTrace:
    """A file as the analysis takes it: time (s) and the specific force the analysis reads (m/s^2,
    positive toward the tail: the axial one, or the 3-axis resultant), the axial one, the lateral
    components (m/s^2) and pore pressure (kPa) where the file has them, and ``info``: a JSON-ready
    account of the file (format, channels used and missing, rows lost, the stitching, the axis)."""

    source: str
    format: str
    t_s: FloatArray
    accel_mps2: FloatArray
    axial_mps2: FloatArray
    lateral_mps2: tuple[FloatArray, FloatArray] | None = None
    pore_kpa: FloatArray | None = None
    info: dict[str, Any] = field(default_factory=dict)


#: what the analysis reads: the axial accelerometers (as the maker's processing does), or the
#: resultant of the axial and lateral ones (signed by the axial): for a tilted probe whose travel
#: and gravity are vertical, the axial channel reads only cos(tilt) of it
AXES = ("axial", "resultant")


def load_trace(path: str | Path, fmt: str | None = None, calibration: Calibration | None = None,
               stitch_config: StitchConfig | None = None, axis: str = "axial",
               columns: CsvColumns | None = None) -> LoadedTrace:
    """Read one file (``columns``: a trace CSV's time and acceleration columns, where it does
    not name them the usual way). Raises TraceError / LogFormatError (one line naming the
    file)."""
    if axis not in AXES:
        raise LogFormatError(f"unknown axis {axis!r} (known: {', '.join(AXES)})")
    name = format_of(path, fmt)
    src = str(path)
    if name == "csv" and columns is None and csv_ranges(path):
        return _ranges_csv(src, stitch_config)
    if name == "csv":
        notes: list[str] = []
        t, a = read_trace_csv(path, notes, columns)
        return LoadedTrace(src, name, t, a, a,
                           info={"format": name, **({"notes": notes} if notes else {})})
    if calibration is None:
        raise LogFormatError(f"{src}: a BlueDrop log needs --calibration CAL.toml")
    log = apply_calibration(read_log(path), calibration, where=src)
    ranges = [RangeChannel(n, log.full_scale_g[n], v) for n, v in log.accel_g.items()]
    st = stitch(ranges, cfg=stitch_config)
    lateral = None
    if log.tilt_x_g is not None and log.tilt_y_g is not None:
        lateral = (log.tilt_x_g * G0_MPS2, log.tilt_y_g * G0_MPS2)
    notes = list(log.notes)
    axial = st.values * G0_MPS2
    used = axial
    if axis == "resultant":
        if lateral is None:
            notes.append("axis resultant asked, but the tilt channels are not calibrated: axial used")
            axis = "axial"
        else:
            used = np.where(axial < 0, -1.0, 1.0) * np.sqrt(axial**2 + lateral[0]**2 + lateral[1]**2)
    if st.clipped:
        notes.append(f"{st.clipped} samples beyond every range (clipped)")
    info: dict[str, Any] = {
        "format": name, "instrument": calibration.instrument or None,
        "sample_rate_hz": log.sample_rate_hz, "rows": int(log.t_s.size), "lost_rows": log.lost_rows,
        "channels": sorted(set(calibration.channels)), "missing": log.missing,
        "stitch": [{"range": c.name, "full_scale_g": log.full_scale_g[c.name], "bias_g": c.bias,
                    "gain": c.gain, "fit": c.fit.value, "n_overlap": c.n_overlap,
                    "share": st.share_by_range()[c.name]} for c in st.calibrations],
        "clipped_samples": st.clipped, "axis": axis, "notes": notes,
    }
    return LoadedTrace(src, name, log.t_s, used, axial, lateral, log.pore_kpa, info)


def _ranges_csv(src: str, stitch_config: StitchConfig | None) -> LoadedTrace:
    """A trace CSV of several ranges (a multi-range board's), stitched as the live service does
    (onboard.service.ranges): values in g, cross-calibrated on the whole file."""
    notes: list[str] = []
    t, cols = read_ranges_csv(src, notes)
    ranges = [RangeChannel(f"{g:g}g", g, v / G0_MPS2) for g, v in cols]
    if len({c.name for c in ranges}) != len(ranges):
        raise LogFormatError(f"{src}: two columns of one range")
    st = stitch(ranges, cfg=stitch_config)
    axial = st.values * G0_MPS2
    notes += [f"{st.clipped} samples beyond every range (clipped)"] if st.clipped else []
    info: dict[str, Any] = {
        "format": "csv", "ranges_g": [g for g, _ in cols],
        "stitch": [{"range": c.name, "bias_g": c.bias, "gain": c.gain, "fit": c.fit.value,
                    "n_overlap": c.n_overlap, "share": st.share_by_range()[c.name]}
                   for c in st.calibrations],
        "clipped_samples": st.clipped, "notes": notes,
    }  # fmt: skip
    return LoadedTrace(src, "csv", t, axial, axial, info=info)
