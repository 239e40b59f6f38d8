"""Disk trouble, against the real service process: the recordings folder is full (a 1 MiB tmpfs
filled up, mounted by the test: this needs root, as here and in CI) or is not a folder at all (a
file in its place). The impact is still reported over MAVLink, a STATUSTEXT and the heartbeat's
CRITICAL say the recording failed, and once space returns the next impact is recorded and the
heartbeat clears."""

from __future__ import annotations

import contextlib
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from procs import Gcs, start_board, start_service, stop_all

from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.recorder import Recorder, read_recording

CRITICAL = int(dialect.MAV_STATE_CRITICAL)


@contextlib.contextmanager
def _full_tmpfs(folder: Path) -> Iterator[Path]:
    """A 1 MiB tmpfs at ``folder``, filled up; yields the filler file (delete it to free space)."""
    folder.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(folder)],
                       capture_output=True, text=True, timeout=10)  # fmt: skip
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {r.stderr.strip()}")
    try:
        filler = folder / "filler"
        with contextlib.suppress(OSError), open(filler, "wb", buffering=0) as f:
            for _ in range(1024):
                f.write(b"\0" * 4096)
        yield filler
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True, timeout=10)


@contextlib.contextmanager
def _file_in_place(folder: Path) -> Iterator[Path]:
    folder.write_text("not a folder\n")
    yield folder


@pytest.mark.parametrize("trouble", ["full", "not_a_folder"])
def test_recording_failure_keeps_reporting_says_so_and_recovers(tmp_path: Path, trouble: str) -> None:
    rec = tmp_path / "rec"
    gcs = Gcs(MavCodec(255, 190))
    svc = board = None
    with (_full_tmpfs if trouble == "full" else _file_in_place)(rec) as blocker:
        try:
            svc, port = start_service(tmp_path / "logs", gcs.port, "--recordings", str(rec),
                                      "--duration", "30")  # fmt: skip
            board = start_board(tmp_path / "logs", port, "cohesive@1,cohesive@5",
                                "--exit-after-drops", "2", "--duration", "20")  # fmt: skip
            reports = lambda: gcs.of("SOILPROBE_SOIL_REPORT")  # noqa: E731
            assert gcs.listen(15.0, lambda h: len(reports()) >= 1), svc.output()[-2000:]
            t_fail = time.monotonic()
            assert gcs.listen(3.0, lambda h: any(t.startswith("recording failed: ")
                                                 for t in gcs.texts()))  # fmt: skip
            assert gcs.listen(2.5, lambda h: any(m.system_status == CRITICAL
                                                 for m in gcs.of("HEARTBEAT", t_fail)))
            blocker.unlink()  # space (or the folder) comes back
            if trouble == "not_a_folder":
                rec.mkdir()
            assert gcs.listen(15.0, lambda h: len(reports()) >= 2), svc.output()[-2000:]
            t_ok = time.monotonic()
            assert gcs.listen(2.5, lambda h: any(m.system_status != CRITICAL
                                                 for m in gcs.of("HEARTBEAT", t_ok)))
            svc.popen.terminate()
            end = svc.finish(15.0)
            board.finish(10.0)
            files = Recorder(rec).list()
            contents = [read_recording(f) for f in files]  # before the tmpfs goes
        finally:
            stop_all([board, svc])
            gcs.close()
    assert end.clean, end.describe()
    fail_text = next(t for t in gcs.texts() if t.startswith("recording failed: "))
    whys = ("No space left on device",) if trouble == "full" else ("Not a directory", "File exists")
    assert any(w in fail_text for w in whys), fail_text
    assert [r.impact_id for r in reports()] == [1, 2]  # both impacts reported
    (only,) = contents  # the second one recorded, nothing half-written left
    assert only.report is not None and only.report.impact_id == 2
    assert " 2 reports, 1 recordings, 1 recording failures" in svc.stderr()
