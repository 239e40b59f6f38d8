"""The JSON-lines report log: one JSON object per soil report, appended as it arrives.

A record is ``SoilReport.to_dict()`` plus ``received_utc`` (ISO 8601, UTC, microseconds) and
``system_id``: the same object ``--json`` prints on stdout.
"""

from __future__ import annotations

import json
import math
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from groundstation.errors import GroundStationError
from onboard.report import SoilReport


def utc_iso(unix_time_s: float) -> str:
    """``2026-12-14T18:30:00.123456Z`` for a Unix time in s."""
    return datetime.fromtimestamp(unix_time_s, UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _finite(x: Any) -> Any:
    """NaN/inf anywhere (e.g. inside intervals) as None: the log must stay strict JSON."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def report_record(report: SoilReport, system_id: int, received_unix_s: float) -> dict[str, Any]:
    """The log/``--json`` object of one report (pure)."""
    d = _finite(report.to_dict())
    d["received_utc"] = utc_iso(received_unix_s)
    d["system_id"] = system_id
    return dict(d)


def record_line(record: dict[str, Any]) -> str:
    """One JSON line (no newline), strict JSON."""
    return json.dumps(record, allow_nan=False, separators=(", ", ": "))


class ReportLog:
    """Appends records to ``path`` (created with its folder if missing), one line each, flushed
    and fsynced per line so a crash loses at most the line being written."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file: TextIO = path.open("a", encoding="utf-8")
        except OSError as exc:
            raise GroundStationError(f"--log: cannot open {path}: {exc.strerror}") from exc

    def append(self, record: dict[str, Any]) -> None:
        try:
            self._file.write(record_line(record) + "\n")
            self._file.flush()
            os.fsync(self._file.fileno())
        except OSError as exc:
            raise GroundStationError(f"--log: cannot write {self.path}: {exc.strerror}") from exc

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ReportLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
