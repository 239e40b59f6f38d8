"""The recordings folder: one finished MCAP file per impact, crash-safe. This module owns the paths.

A file is written as ``NAME.mcap.part``, fsynced and renamed to ``NAME.mcap``, so a ``.mcap`` file
is always complete. :meth:`Recorder.recover` salvages the ``.part`` files a crash left behind.
"""

from __future__ import annotations

import builtins
import contextlib
import logging
import math
import os
import socket
import time
from collections.abc import Callable
from dataclasses import replace
from datetime import UTC, datetime
from importlib import metadata as pkg_metadata
from pathlib import Path

from onboard.errors import RecordingError
from onboard.recorder.record import ImpactRecord
from onboard.recorder.recover import salvage, write_salvage
from onboard.recorder.writer import write_impact

log = logging.getLogger(__name__)

SUFFIX = ".mcap"
PART = ".part"
CORRUPT = ".corrupt"
RECOVERED = ".recovered.mcap"


def _fsync_dir(folder: Path) -> None:
    # The rename is only durable once the directory entry is on disk.
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _why(e: OSError) -> str:
    return e.strerror or str(e)


def default_metadata() -> dict[str, str]:
    """What a recording says about where it was made, where the caller does not say it."""
    try:
        version = pkg_metadata.version("soilprobe")
    except pkg_metadata.PackageNotFoundError:
        version = "unknown"
    return {"software_version": version, "model_reading": "paper", "dialect_version": "unknown",
            "host": socket.gethostname()}


def _free_name(path: Path) -> Path:
    """``path``, or ``path`` with ``.1``, ``.2``... before the suffix if taken (never overwrite)."""
    if not path.exists():
        return path
    n = 1
    while (cand := path.with_name(f"{path.name}.{n}")).exists():
        n += 1
    return cand


class Recorder:
    """Writes impact recordings into ``folder`` (created when first needed). ``wall_clock`` gives
    the UTC time (s since the epoch) that names the files. Metadata the caller leaves out
    (software version, model reading, dialect version, host) gets :func:`default_metadata`."""

    def __init__(self, folder: str | Path, wall_clock: Callable[[], float] = time.time) -> None:
        self.folder = Path(folder)
        self._wall_clock = wall_clock
        self._defaults = default_metadata()

    def _stem(self, impact_id: int) -> tuple[str, str]:
        t = self._wall_clock()
        when = datetime.fromtimestamp(t if math.isfinite(t) else 0.0, tz=UTC)
        stem = f"{when:%Y%m%dT%H%M%S}.{when.microsecond:06d}Z_impact-{impact_id:06d}"
        return stem, when.isoformat(timespec="microseconds").replace("+00:00", "Z")

    def _unused(self, stem: str) -> Path:
        n = 0
        while True:
            name = stem if n == 0 else f"{stem}-{n}"
            final = self.folder / f"{name}{SUFFIX}"
            if not final.exists() and not final.with_name(final.name + PART).exists():
                return final
            n += 1

    def record(self, record: ImpactRecord) -> Path:
        """Write one impact; return the finished file's path.

        Raises RecordingError (one line) if the folder is unwritable or full; the half-written
        ``.part`` of this attempt is removed and nothing recorded before is touched.
        """
        stem, utc = self._stem(record.impact.impact_id)
        record = replace(record, metadata={**self._defaults, **record.metadata,
                                           "recorded_utc": utc})
        final = self._unused(stem)
        part = final.with_name(final.name + PART)
        created = finished = False
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            with open(part, "xb") as f:
                created = True
                write_impact(f, record)
                f.flush()
                os.fsync(f.fileno())
            os.replace(part, final)
            finished = True
        except OSError as e:
            raise RecordingError(f"{self.folder}: cannot write {final.name} ({_why(e)})") from None
        finally:
            if created and not finished:  # our own half-written attempt, not a crash's leftover
                with contextlib.suppress(OSError):
                    part.unlink()
        try:
            _fsync_dir(self.folder)
        except OSError as e:  # the file is complete; only the rename's durability is in doubt
            log.warning("%s: cannot fsync the folder (%s)", self.folder, _why(e))
        log.info("recorded impact %d to %s", record.impact.impact_id, final)
        return final

    def recover(self) -> builtins.list[str]:
        """Salvage every ``NAME.mcap.part`` in the folder: its complete chunks go to a new finished
        ``NAME.recovered.mcap``; the original is moved aside as ``NAME.mcap.part.corrupt`` (data
        is never deleted). Returns one line per file saying what was done."""
        if not self.folder.is_dir():
            return []
        done = []
        for part in sorted(self.folder.glob(f"*{SUFFIX}{PART}")):
            stem = part.name[: -len(SUFFIX + PART)]
            try:
                found = salvage(part.read_bytes())
                line = f"{part.name}: nothing recoverable"
                if found.messages:
                    out = _free_name(self.folder / f"{stem}{RECOVERED}")
                    tmp = out.with_name(out.name + ".tmp")
                    with open(tmp, "wb") as f:
                        write_salvage(f, found, part.name)
                        f.flush()
                        os.fsync(f.fileno())
                    os.replace(tmp, out)
                    line = f"{part.name}: recovered {len(found.messages)} messages into {out.name}"
                corrupt = _free_name(part.with_name(part.name + CORRUPT))
                os.replace(part, corrupt)
                _fsync_dir(self.folder)
            except OSError as e:
                line = f"{part.name}: cannot recover ({_why(e)}); left in place"
                log.warning("%s", line)
                done.append(line)
                continue
            stopped = f" (reading stopped at {found.stopped_by})" if found.stopped_by else ""
            line += f"{stopped}; original kept as {corrupt.name}"
            log.warning("%s", line)
            done.append(line)
        return done

    def list(self) -> builtins.list[Path]:
        """The finished recordings (``*.mcap``, recovered ones included), oldest first."""
        if not self.folder.is_dir():
            return []
        return sorted(p for p in self.folder.glob(f"*{SUFFIX}") if p.is_file())
