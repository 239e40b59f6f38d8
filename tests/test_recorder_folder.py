"""Recordings folder: names, atomic finish, recovery after a crash, disk trouble."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from onboard.errors import RecordingError
from onboard.recorder import Recorder, read_recording, topics
from onboard.recorder.sample_record import paper_record

ROOT = Path(__file__).resolve().parents[1]
T0 = 1_797_272_100.123456  # 2026-12-14T18:15:00.123456Z


def clock(*times: float):
    it = iter(times)
    return lambda: next(it)


def test_file_names_sort_by_time_and_carry_the_impact_id(tmp_path, record):
    rec = Recorder(tmp_path / "rec", wall_clock=clock(T0, T0 + 100.5, T0 + 100.5))
    first = rec.record(record)
    assert first.name == "20261214T181500.123456Z_impact-000042.mcap"
    second = rec.record(paper_record(impact_id=7))
    third = rec.record(paper_record(impact_id=7))  # same microsecond, same id: never overwrite
    assert second.name == "20261214T181640.623456Z_impact-000007.mcap"
    assert third != second and third.exists() and second.exists()
    assert rec.list() == sorted([first, second, third])
    assert not list((tmp_path / "rec").glob("*.part"))
    got = read_recording(first)
    assert got.report == record.analysis.report
    assert got.metadata["recorded_utc"] == "2026-12-14T18:15:00.123456Z"


def test_list_of_a_missing_folder_is_empty(tmp_path):
    assert Recorder(tmp_path / "none").list() == []
    assert Recorder(tmp_path / "none").recover() == []


def test_truncated_part_is_recovered_and_kept_aside(tmp_path, mcap_bytes, record):
    folder = tmp_path / "rec"
    folder.mkdir()
    stem = "20261214T181500.123456Z_impact-000042"
    cut = mcap_bytes[: int(len(mcap_bytes) * 0.6)]
    (folder / f"{stem}.mcap.part").write_bytes(cut)
    done = Recorder(folder).recover()
    assert len(done) == 1 and "recovered" in done[0] and f"{stem}.recovered.mcap" in done[0]
    assert (folder / f"{stem}.mcap.part.corrupt").read_bytes() == cut  # never delete data
    assert not (folder / f"{stem}.mcap.part").exists()
    out = folder / f"{stem}.recovered.mcap"
    got = read_recording(out)  # a valid, finished file
    assert got.report == record.analysis.report  # report and raw samples come first
    assert len(got.batches) == 40 and 0 < got.message_count < 50
    assert got.metadata == record.metadata
    assert Recorder(folder).list() == [out]
    assert Recorder(folder).recover() == []  # nothing left to do


def test_part_with_nothing_complete_is_moved_aside_only(tmp_path, mcap_bytes):
    folder = tmp_path / "rec"
    folder.mkdir()
    (folder / "a.mcap.part").write_bytes(mcap_bytes[:300])
    done = Recorder(folder).recover()
    assert len(done) == 1 and "nothing recoverable" in done[0]
    assert (folder / "a.mcap.part.corrupt").exists()
    assert Recorder(folder).list() == []


_CRASH = """
import os, signal, sys
from onboard.recorder import Recorder
from onboard.recorder import folder as folder_mod
from onboard.recorder.sample_record import paper_record

real = folder_mod.write_impact

class Killer:
    def __init__(self, f):
        self.f, self.n = f, 0
    def write(self, b):
        room = int(sys.argv[2]) - self.n
        if len(b) > room:  # the kill lands in the middle of this write
            self.f.write(bytes(b[:room]))
            self.f.flush()
            os.kill(os.getpid(), signal.SIGKILL)
        self.n += self.f.write(b)
        return len(b)
    def tell(self):
        return self.f.tell()
    def flush(self):
        self.f.flush()

folder_mod.write_impact = lambda f, rec: real(Killer(f), rec)
Recorder(sys.argv[1]).record(paper_record())
"""


def test_kill_9_while_writing_leaves_only_a_part_that_recovers(tmp_path, mcap_bytes):
    folder = tmp_path / "rec"
    proc = subprocess.run([sys.executable, "-c", _CRASH, str(folder), str(len(mcap_bytes) // 8)],
                          cwd=ROOT, capture_output=True, timeout=60)
    assert proc.returncode == -9, proc.stderr.decode()
    rec = Recorder(folder)
    assert rec.list() == []  # no half-written .mcap
    parts = list(folder.glob("*.mcap.part"))
    assert len(parts) == 1
    done = rec.recover()
    assert "recovered" in done[0]
    (recovered,) = rec.list()
    assert recovered.name.endswith(".recovered.mcap")
    got = read_recording(recovered)
    assert got.report is not None and 0 < len(got.batches) < 40  # report first, then samples


def test_unwritable_folder_raises_recording_error(tmp_path, record):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(RecordingError, match="cannot write"):
        Recorder(blocker).record(record)
    with pytest.raises(RecordingError):
        Recorder(blocker / "sub").record(record)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_raises_recording_error(tmp_path, record):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(RecordingError, match="cannot write"):
            Recorder(folder).record(record)
    finally:
        folder.chmod(0o700)


_FULL = """
import resource, signal, sys
from onboard.errors import RecordingError
from onboard.recorder import Recorder
from onboard.recorder.sample_record import paper_record

signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a full disk: writes fail with an OSError
resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
try:
    Recorder(sys.argv[1]).record(paper_record(impact_id=2))
except RecordingError as e:
    print(e)
    sys.exit(3)
"""


def test_full_disk_raises_recording_error_and_leaves_earlier_files_alone(tmp_path, record):
    folder = tmp_path / "rec"
    earlier = Recorder(folder, wall_clock=clock(T0)).record(record)
    before = earlier.read_bytes()
    proc = subprocess.run([sys.executable, "-c", _FULL, str(folder)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3, proc.stderr
    assert "cannot write" in proc.stdout and "impact-000002" in proc.stdout
    assert earlier.read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == [earlier.name]  # no .part left behind
    assert read_recording(earlier).report == record.analysis.report


def test_recovered_file_names_its_source(tmp_path, mcap_bytes):
    from mcap.reader import make_reader

    folder = tmp_path / "rec"
    folder.mkdir()
    (folder / "x.mcap.part").write_bytes(mcap_bytes[:-100])
    Recorder(folder).recover()
    with open(folder / "x.recovered.mcap", "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f, validate_crcs=True).iter_metadata()}
    assert meta[topics.RECOVERY_METADATA_NAME]["source"] == "x.mcap.part"


def test_metadata_the_caller_leaves_out_gets_defaults(tmp_path, record):
    from dataclasses import replace

    path = Recorder(tmp_path, wall_clock=clock(T0)).record(replace(record, metadata={"host": "p1"}))
    meta = read_recording(path).metadata
    assert meta["host"] == "p1" and meta["model_reading"] == "paper"
    assert meta["software_version"] and meta["dialect_version"]
