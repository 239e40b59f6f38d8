"""SITL replay: recorded batches go out exactly, CSVs round-trip within an LSB, campaigns are one
continuous stream; the CLI over loopback UDP."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from onboard.errors import ConfigError
from onboard.link.codec import MavCodec
from onboard.link.control import COMPID_BOARD
from onboard.link.messages import msg_to_batch
from onboard.link.transport import MemoryBus, UdpTransport
from onboard.recorder import read_recording, write_impact
from onboard.recorder.sample_record import paper_record
from onboard.samples import SampleBatch
from onboard.tracefile import write_trace_csv
from sim_sitl.__main__ import main
from sim_sitl.replay import (
    DEFAULT_CSV_LSB_MPS2,
    ReplaySource,
    expand_paths,
    load_source,
    plan_campaign,
    replay,
    trace_batches,
)

ROOT = Path(__file__).resolve().parents[1]


def key(b: SampleBatch) -> tuple[Any, ...]:
    """What must arrive unchanged: time, seq, rate and scale as float32 (the wire), counts."""
    return (b.t_first_us, b.seq % 65536, np.float32(b.rate_hz), np.float32(b.scale_mps2),
            tuple(int(c) for c in b.counts))


def batches_of(msgs: list[Any]) -> list[SampleBatch]:
    return [msg_to_batch(m, 0.0, 1) for m in msgs if m.get_type() == "SOILPROBE_SAMPLE_BATCH"]


@pytest.fixture
def mcap(tmp_path: Path) -> Path:
    p = tmp_path / "impact_0042.mcap"
    write_impact(p, paper_record(drop_batch=7))  # one batch lost on the way in
    return p


def test_replay_mcap_over_udp_sends_the_recorded_batches_exactly(mcap: Path) -> None:
    recorded = read_recording(mcap).batches
    with UdpTransport(("127.0.0.1", 0), None) as rx:
        proc = subprocess.Popen(
            [sys.executable, "-m", "sim_sitl", "replay", str(mcap), "--speed", "0", "--gap-s", "0.2",
             "--target", f"127.0.0.1:{rx.local_addr[1]}"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        codec, msgs, t_end = MavCodec(255, 190), [], time.monotonic() + 20
        while time.monotonic() < t_end:
            got = rx.recv(0.2)
            if got is not None:
                msgs += codec.decode(got[0])
            elif proc.poll() is not None:
                break
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err.decode()
    assert msgs[0].get_type() == "HEARTBEAT"
    assert all(m.get_srcComponent() == COMPID_BOARD for m in msgs)
    got = batches_of(msgs)
    recorded_keys = {b.t_first_us for b in recorded}
    inside = [b for b in got if b.t_first_us in recorded_keys]
    assert [key(b) for b in inside] == [key(b) for b in recorded]  # the seq gap is kept too
    rest = [b for b in got if b.t_first_us not in recorded_keys]
    assert rest and all(np.all(b.counts == round(9.81 / 0.05)) for b in rest)
    # one stream: times never go back, seq continuous apart from the recorded loss
    assert all(b.t_first_us > a.t_first_us for a, b in zip(got, got[1:], strict=False))
    gaps = [(b.seq - a.seq) % 65536 for a, b in zip(got, got[1:], strict=False)]
    assert sorted(set(gaps)) == [1, 2] and gaps.count(2) == 1


def test_campaign_is_continuous_and_later_files_are_shifted(mcap: Path, tmp_path: Path) -> None:
    a = load_source(mcap)
    plan = plan_campaign([a, a], gap_s=0.5, gravity_mps2=9.81)
    bs = [s.batch for s in plan]
    t = np.concatenate([b.t_s for b in bs])
    assert (np.diff(t) > 0).all()
    # every sample on one 20 kHz grid except the recorded lost batch
    steps = np.round(np.diff(t) * 20_000).astype(int)
    assert sorted(set(steps)) == [1, 101]  # batch 7 (100 samples) missing, twice
    assert (steps == 101).sum() == 2
    first = [b for b in bs if b.t_first_us in {x.t_first_us for x in a.batches}]
    assert len(first) == len(a.batches)  # the first file keeps its own times
    second_start = a.batches[0].t_first_us + round((0.2 + 0.5) * 1e6)
    assert any(b.t_first_us == second_start for b in bs)  # 0.2 s impact + 0.5 s gap later
    sends = [s.send_at_s for s in plan]
    assert sends == sorted(sends) and sends[-1] == pytest.approx(t[-1] - t[0] + 5e-5)
    assert expand_paths([tmp_path]) == [mcap]


def test_csv_replay_round_trips_within_one_lsb(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    t = 0.25 + np.arange(5000) / 10_000.0
    accel = 9.81 + rng.normal(0, 30.0, t.size)
    accel[2000:2100] = 900.0
    p = tmp_path / "trace.csv"
    write_trace_csv(p, t, accel)
    src = load_source(p)
    assert src.batches[0].scale_mps2 == DEFAULT_CSV_LSB_MPS2 and src.batches[0].rate_hz == 10_000.0
    bus = MemoryBus()
    tx, rx = bus.endpoint("replay"), bus.endpoint("service")
    clock = [0.0]
    stats = replay(plan_campaign([src], gap_s=0.1), tx, MavCodec(1, COMPID_BOARD),
                   speed=1.0, clock=lambda: clock[0], sleep=lambda d: clock.__setitem__(0, clock[0] + d))
    assert clock[0] == pytest.approx(0.5 + 0.1 + 0.1, abs=0.01)  # paced in sensor time
    codec, msgs = MavCodec(255, 190), []
    while (got := rx.recv(0.0)) is not None:
        msgs += codec.decode(got[0])
    got_b = [b for b in batches_of(msgs) if b.t_first_us >= 250_000 and b.t_first_us < 750_000]
    ts = np.concatenate([b.t_s for b in got_b])
    a = np.concatenate([b.accel_mps2 for b in got_b])
    assert ts.size == t.size and np.allclose(ts, t, atol=1e-6)
    assert np.max(np.abs(a - accel)) <= DEFAULT_CSV_LSB_MPS2
    assert stats["heartbeats"] == 1 and stats["batches"] == len(batches_of(msgs))
    # a peak beyond 400 g gets a coarser scale that fits
    big = trace_batches(t, accel * 10.0)
    assert big[0].scale_mps2 == pytest.approx(np.abs(accel * 10).max() / 32767)


def test_speed_scales_pacing_and_zero_is_bounded(mcap: Path) -> None:
    plan = plan_campaign([load_source(mcap)], gap_s=0.0)
    for speed, expect_s in ((2.0, 0.1), (0.0, len(plan) / 20_000)):
        clock = [0.0]
        bus = MemoryBus()
        tx, _rx = bus.endpoint("a"), bus.endpoint("b")
        replay(plan, tx, MavCodec(1, COMPID_BOARD), speed=speed, clock=lambda c=clock: c[0],
               sleep=lambda d, c=clock: c.__setitem__(0, c[0] + d))
        assert clock[0] == pytest.approx(expect_s, abs=0.003)


def test_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(tmp_path / "nope.mcap")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap")
    assert main(["replay", str(bad)]) == 2
    assert "corrupt" in capsys.readouterr().err
    assert main(["replay", str(tmp_path), "--speed", "-1"]) == 2
    with pytest.raises(ConfigError, match="no sample batches"):
        plan_campaign([ReplaySource("x", ())])
