"""Trace CSV files (``time_s,accel_mps2``): the one place that reads and writes them."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from onboard.errors import TraceError

HEADER = ("time_s", "accel_mps2")


def write_trace_csv(dest: str | Path | IO[str], t_s: NDArray[np.float64],
                    accel_mps2: NDArray[np.float64]) -> None:
    """Write a trace to a path or a text stream (times to 1 ns, accelerations to 1e-6 m/s^2)."""
    if isinstance(dest, (str, Path)):
        with open(dest, "w", newline="") as f:
            write_trace_csv(f, t_s, accel_mps2)
        return
    dest.write(",".join(HEADER) + "\n")
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([t_s, accel_mps2]), fmt=("%.9f", "%.6f"), delimiter=",")
    dest.write(buf.getvalue())


def read_trace_csv(src: str | Path | IO[str]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Read (t_s, accel_mps2). Raises TraceError with one line naming the problem."""
    if isinstance(src, (str, Path)):
        try:
            with open(src, newline="") as f:
                return read_trace_csv(f)
        except OSError as e:
            raise TraceError(f"{src}: cannot read ({e.strerror})") from None
        except UnicodeDecodeError:
            raise TraceError(f"{src}: not a text CSV file") from None
    rows = csv.reader(src)
    header = next(rows, None)
    if header is None:
        raise TraceError("empty file: expected the header 'time_s,accel_mps2'")
    names = [h.strip() for h in header]
    if "time_s" not in names or "accel_mps2" not in names:
        raise TraceError(f"no header: expected columns 'time_s,accel_mps2', got {','.join(names)!r}")
    it, ia = names.index("time_s"), names.index("accel_mps2")
    t: list[float] = []
    a: list[float] = []
    for n, row in enumerate(rows, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            tv, av = float(row[it]), float(row[ia])
        except (ValueError, IndexError):
            raise TraceError(f"line {n}: non-numeric or missing cell in {','.join(row)!r}") from None
        if not (math.isfinite(tv) and math.isfinite(av)):
            raise TraceError(f"line {n}: non-finite value")
        t.append(tv)
        a.append(av)
    if not t:
        raise TraceError("empty file: a header but no samples")
    ta = np.asarray(t)
    bad = np.flatnonzero(np.diff(ta) <= 0)
    if bad.size:
        raise TraceError(f"line {int(bad[0]) + 3}: time not increasing ({ta[bad[0]]} -> {ta[bad[0] + 1]})")
    return ta, np.asarray(a)
