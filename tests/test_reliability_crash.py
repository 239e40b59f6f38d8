"""Crashes, against the real service process: ``kill -9`` during an impact leaves every earlier
recording intact (CRC-checked); a restart salvages or moves aside the interrupted file under a
clear name and carries on. SIGINT and SIGTERM during an analysis finish the open impact's
recording and report, and exit 0."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from procs import Gcs, start_board, start_service, stop_all

from onboard.link.codec import MavCodec
from onboard.recorder import Recorder, read_recording


def _reports(gcs: Gcs) -> int:
    return len(gcs.of("SOILPROBE_SOIL_REPORT"))


def _kill_during_third_impact(svc_pid: int, rec: Path, log_text: Callable[[], str],
                              timeout_s: float) -> str:  # fmt: skip
    """SIGKILL the service the moment a ``.part`` shows up in ``rec`` (the third impact being
    written), or else right after the third impact closed (its analysis running); say which."""
    deadline = time.monotonic() + timeout_s
    closed_at: float | None = None
    next_log = 0.0
    while time.monotonic() < deadline:
        if any(n.endswith(".mcap.part") for n in os.listdir(rec)):
            os.kill(svc_pid, signal.SIGKILL)
            return "while writing"
        now = time.monotonic()
        if closed_at is None and now >= next_log:
            next_log = now + 0.01
            if "impact 3 closed" in log_text():
                closed_at = now
        if closed_at is not None and (now - closed_at > 0.5 or len(os.listdir(rec)) >= 3):
            os.kill(svc_pid, signal.SIGKILL)
            return "while analysing"
        time.sleep(0.0002)
    raise AssertionError("the third impact never closed")


def test_kill_9_during_an_impact_then_restart_recovers_and_carries_on(tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    rec.mkdir()
    gcs = Gcs(MavCodec(255, 190))
    svc, port = start_service(tmp_path / "a", gcs.port, "--recordings", str(rec), "--duration", "40")
    board = svc2 = board2 = None
    try:
        board = start_board(tmp_path / "a", port, "frictional@1,cohesive@3.5,gravel@6",
                            "--exit-after-drops", "3", "--duration", "30")  # fmt: skip
        assert gcs.listen(25.0, lambda h: _reports(gcs) >= 2), svc.output()[-2000:]
        # the report goes out before the recording is written: wait for the second file too
        assert gcs.listen(5.0, lambda h: len(list(rec.glob("*.mcap"))) >= 2), os.listdir(rec)
        how = _kill_during_third_impact(svc.pid, rec, svc.stderr, 15.0)
        end = svc.finish(5.0)
        assert end.returncode == -signal.SIGKILL, end.describe()
        board.finish(15.0)
        finished = sorted(rec.glob("*.mcap"))
        parts = sorted(rec.glob("*.mcap.part"))
        assert len(finished) >= 2 and len(finished) + len(parts) <= 3, (how, os.listdir(rec))
        for f in finished:  # every earlier impact intact: all chunk, data and summary CRCs
            contents = read_recording(f)
            assert contents.report is not None and contents.batches
        if not parts:
            # The kill came before the third file was opened (or after it was renamed): plant the
            # cut-off file such a crash leaves, a quarter of a real recording, to test the restart.
            data = finished[-1].read_bytes()
            (rec / "20990101T000000.000000Z_impact-000003.mcap.part").write_bytes(data[: len(data) // 4])
        # restart on the same folder: it recovers the .part and carries on with a new drop
        gcs.heard.clear()
        svc2, port2 = start_service(tmp_path / "b", gcs.port, "--recordings", str(rec),
                                    "--exit-after-impacts", "1", "--duration", "30")  # fmt: skip
        board2 = start_board(tmp_path / "b", port2, "cohesive@1", "--exit-after-drops", "1",
                             "--duration", "20")  # fmt: skip
        assert gcs.listen(25.0, lambda h: _reports(gcs) >= 1), svc2.output()[-2000:]
        end2 = svc2.finish(15.0)
        assert end2.clean, end2.describe() + svc2.output()[-2000:]
        board2.finish(10.0)
    finally:
        stop_all([board, svc, board2, svc2])
        gcs.close()
    recover_texts = [t for t in gcs.texts() if t.startswith("recover: ")]
    assert len(recover_texts) == 1, gcs.texts()
    assert not list(rec.glob("*.mcap.part")), os.listdir(rec)  # nothing left half-done
    corrupt = list(rec.glob("*.mcap.part.corrupt"))
    assert len(corrupt) == 1  # the original moved aside, not deleted
    recovered = list(rec.glob("*.recovered.mcap"))
    if recovered:  # complete chunks salvaged into a finished, CRC-valid file
        assert "recovered" in recover_texts[0]
        salvaged = read_recording(recovered[0])
        assert salvaged.metadata.get("software_version")
    else:
        assert "nothing recoverable" in recover_texts[0], recover_texts
    files = Recorder(rec).list()
    for f in files:
        read_recording(f)
    assert len([f for f in files if ".recovered" not in f.name]) == len(finished) + 1


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_during_analysis_finishes_the_recording_and_exits_0(tmp_path: Path, sig: int) -> None:
    rec = tmp_path / "rec"
    gcs = Gcs(MavCodec(255, 190))
    svc, port = start_service(tmp_path, gcs.port, "--recordings", str(rec), "--duration", "30")
    board = None
    try:
        board = start_board(tmp_path, port, "gravel@1", "--exit-after-drops", "1", "--duration", "20")
        assert svc.wait_for_text("impact 1 closed", 20.0), svc.output()[-2000:]
        svc.popen.send_signal(sig)
        reported_before = _reports(gcs)
        end = svc.finish(15.0)
        board.finish(10.0)
        gcs.listen(0.5)
    finally:
        stop_all([board, svc])
        gcs.close()
    assert end.clean, end.describe() + svc.output()[-2000:]
    assert reported_before == 0 or _reports(gcs) == 1
    assert _reports(gcs) == 1  # the open impact's report still went out
    (only,) = Recorder(rec).list()
    assert read_recording(only).report is not None
    assert not list(rec.glob("*.part"))
    assert "exit: " in svc.stderr() and " 1 recordings" in svc.stderr()
