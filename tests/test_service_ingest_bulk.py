"""The ingest's bulk paths give what the one-by-one paths give: MavCodec.decode_batches against
decode_batch and decode, Ingest.push_many against push, SampleStream.on_frames against on_frame,
samples.new_batch against SampleBatch(...), on the same datagrams and batches (reordered,
duplicated, lost, restarted, refused), whatever runs they come in."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from test_link_batch_decode import KEY, _norm, batch_frame, datagrams
from test_service_ingest import batch

from onboard.link.codec import MavCodec
from onboard.link.control import COMPID_BOARD
from onboard.link.messages import batch_to_msg
from onboard.samples import SampleBatch, new_batch
from onboard.service.core import ServiceCore
from onboard.service.ingest import Ingest, IngestConfig


def test_new_batch_is_the_dataclass() -> None:
    counts = np.arange(5, dtype=np.int16)
    a = SampleBatch(12, 3, 20000.0, 0.06, counts, 1.5, 7, 2)
    b = new_batch(12, 3, 20000.0, 0.06, counts, 1.5, 7, 2)
    assert type(b) is SampleBatch and repr(a) == repr(b)
    assert (a.t_first_us, a.seq, a.rate_hz, a.scale_mps2, a.counts, a.recv_time_s, a.system_id,
            a.sensor_id) == (b.t_first_us, b.seq, b.rate_hz, b.scale_mps2, b.counts, b.recv_time_s,
                             b.system_id, b.sensor_id)  # fmt: skip
    with pytest.raises(AttributeError):
        b.seq = 4  # type: ignore[misc]  # still frozen


def _messy_batches(seed: int) -> list[SampleBatch]:
    """An in-order stream with reordering, duplicates, losses, a rate change, a bad scale, a step
    back in time, a restart of the numbering and a seq wrap."""
    rng = np.random.default_rng(seed)
    out: list[SampleBatch] = []
    s = 65500
    while len(out) < 3000:
        r = rng.random()
        if r < 0.80:
            out.append(batch(s))
        elif r < 0.86:  # two swapped
            out += [batch(s + 1), batch(s)]
            s += 1
        elif r < 0.90:  # a duplicate of a recent one
            out += [batch(s), batch(s - int(rng.integers(0, 5)))]
        elif r < 0.93:  # lost
            s += int(rng.integers(1, 4))
            out.append(batch(s))
        elif r < 0.94:
            out.append(batch(s, rate=20_000.0 if rng.random() < 0.5 else 10_000.0))
        elif r < 0.95:
            out.append(batch(s, scale=0.0))  # refused: bad_scale
        elif r < 0.96:
            out.append(batch(s, index=s * 100 - 500))  # back in time
        elif r < 0.965:
            s += 5000  # a restart of the board's numbering
            out.append(batch(s))
        else:
            out.append(batch(s, recv=float(rng.random())))
        s += 1
    return out


def _state(ing: Ingest) -> tuple[Any, ...]:
    st = ing.stats
    return (ing._expected, ing._end_us, ing._rate_hz, ing._ok_rate, ing._ok_scale,  # noqa: SLF001
            ing._seen, ing._late_run, ing._back_run, sorted(ing._pending),  # noqa: SLF001
            bytes(ing._seen_at), st.batches, st.samples, st.samples_lost, st.resyncs,  # noqa: SLF001
            dict(st.dropped))  # fmt: skip


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_push_many_is_push_one_by_one(seed: int) -> None:
    batches = _messy_batches(seed)
    rng = np.random.default_rng(seed + 10)
    one, many = Ingest(IngestConfig(window=4)), Ingest(IngestConfig(window=4))
    i = 0
    while i < len(batches):
        run = batches[i:i + int(rng.choice([1, 2, 7, 64, 512]))]
        i += len(run)
        want = [b for x in run for b in one.push(x)]
        got = many.push_many(run)
        assert [id(b) for b in got] == [id(b) for b in want]
        assert _state(many) == _state(one)
    assert one.stats.dropped_total > 50 and one.stats.samples_lost > 0 and one.stats.resyncs > 0


def _frames(seed: int) -> list[bytes]:
    """The probe's batch frames (20 kHz, in order, some lost on the way), other senders' and
    damaged ones."""
    rng = np.random.default_rng(seed)
    board, other = MavCodec(1, COMPID_BOARD), MavCodec(9, COMPID_BOARD)
    out = []
    for i in range(600):
        b = SampleBatch(1_000_000 + i * 5750, i, 20_000.0, 0.0598,
                        rng.integers(-3000, 3000, 115).astype(np.int16))
        d = board.encode(batch_to_msg(board, b))
        if i % 50 != 49:  # one in fifty lost
            out.append(d)
        if i % 37 == 0:
            out.append(batch_frame(other, rng))
        if i % 91 == 0:
            bad = bytearray(d)
            bad[20] ^= 4
            out.append(bytes(bad))
    return out


@pytest.mark.parametrize("key,unsigned_ok", [(None, True), (KEY, True), (KEY, False)],
                         ids=["no key", "key, unsigned samples taken", "key, signed samples only"])
def test_decode_batches_is_decode_batch_one_by_one(key: bytes | None, unsigned_ok: bool) -> None:
    def policy(msgid: int) -> bool:
        return unsigned_ok

    fast, one = (MavCodec(1, 191, key, allow_unsigned=policy) for _ in range(2))
    items = [(d, ("x", 1)) for d in _frames(3) + datagrams(5)]
    got: list[Any] = []
    i = 0
    while i < len(items):
        fs, j = fast.decode_batches(items, i, 1, COMPID_BOARD)
        got += fs
        if j == i:  # not the probe's batch frame: what decode_batch, then decode, make of it
            f = fast.decode_batch(items[i][0])
            got += [f] if f is not None else fast.decode(items[i][0])
            j += 1
        i = j
    want: list[Any] = []
    for d, _ in items:
        f = one.decode_batch(d)
        want += [f] if f is not None else one.decode(d)
    assert [_norm(x) for x in got] == [_norm(x) for x in want]
    assert fast.stats == one.stats and fast.signing_counters() == one.signing_counters()
    assert fast._last_seq == one._last_seq  # noqa: SLF001
    assert (fast.stats["lost_frames"] > 0) == unsigned_ok


def test_core_with_bulk_paths_counts_what_one_by_one_does() -> None:
    """The probe's datagrams through the core in long and short loop iterations: the same
    samples released, the same counters."""
    from onboard.detect import DetectorConfig
    from onboard.link.imu import ImuConfig
    from onboard.physics import Probe
    from onboard.service.config import ServiceConfig
    from onboard.service.params import Settings

    settings = Settings(Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5), DetectorConfig(), 9.81, None, ImuConfig())
    cfg = ServiceConfig(settings=settings, gcs=(("gcs", 1),), recordings=None)
    items = [(d, ("board", 5)) for d in _frames(4) + datagrams(6)]
    results = []
    for step in (1, 3, 512):
        core = ServiceCore(cfg, 0.0, record=False, wall_clock=lambda: 1.8e9)
        for k in range(0, len(items), step):
            core.probe_datagrams(items[k:k + step], 0.001 * k)
        core.tick(10.0)
        st = core.current_stats()
        ring = [(b.seq, b.t_first_us, b.system_id, b.counts.tolist()) for b in core.stream.ring]
        results.append((st.batches, st.samples, st.samples_lost, st.frames_dropped,
                        st.dropped_by_reason, st.probe, core.probe_codec.stats, ring))  # fmt: skip
    assert results[0] == results[1] == results[2]
    assert results[0][0] > 500 and results[0][5] == (1, COMPID_BOARD)


def test_on_frames_is_on_frame_one_by_one() -> None:
    """The first range's frames, another sensor's (dropped), TIME_RESYNC ones and gaps, from a
    stream whose source is not yet known, in runs of any length."""
    from onboard.detect import DetectorConfig
    from onboard.link.imu import ImuConfig
    from onboard.physics import Probe
    from onboard.service.params import Settings
    from onboard.service.stream import _TIME_RESYNC, SampleStream

    settings = Settings(Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5), DetectorConfig(), 9.81, None, ImuConfig())
    rng = np.random.default_rng(8)
    fs = []
    t, seq = 0, 0
    for _ in range(800):
        r = rng.random()
        sensor = 5 if r < 0.05 else 0
        flags = _TIME_RESYNC if 0.05 <= r < 0.07 else 0
        if 0.07 <= r < 0.1:
            seq, t = seq + 2, t + 2 * 5750  # one lost
        counts = rng.integers(-100, 100, 115).astype(np.int16)
        fs.append((1, COMPID_BOARD, sensor, flags, t, 20_000.0, 0.0598, seq % 65536, counts))
        seq, t = seq + 1, t + 5750
    one, many = (SampleStream(settings, IngestConfig()) for _ in range(2))
    i = 0
    while i < len(fs):
        run = fs[i:i + int(rng.choice([1, 5, 100]))]
        i += len(run)
        for f in run:
            one.on_frame(f, 0.5)
        many.on_frames(run, 0.5)
    key = [(b.seq, b.t_first_us, b.sensor_id, b.recv_time_s, id(b.counts)) for b in one._pending]  # noqa: SLF001
    assert [(b.seq, b.t_first_us, b.sensor_id, b.recv_time_s, id(b.counts))
            for b in many._pending] == key  # noqa: SLF001
    assert many.dropped == one.dropped and many.dropped["other_sensor"] > 10
    assert _state(many.ingest) == _state(one.ingest) and one.ingest.stats.resyncs > 5
    assert many.source == one.source == "batch"


def test_batches_to_arrays_is_the_concatenation() -> None:
    from onboard.samples import batches_to_arrays

    rng = np.random.default_rng(2)
    full = [new_batch(1_000_000 + i * 5750, i, 20_000.0, 0.0598,
                      rng.integers(-99, 99, 115).astype(np.int16), 0.0, 1, 0) for i in range(40)]
    mixed = full[:5] + [batch(7, n=40), batch(8, rate=20_000.0, scale=0.02)] + full[5:9]
    for run in (full, full[:1], full[3:4] * 2, mixed):
        t, a = batches_to_arrays(run)
        assert np.array_equal(t, np.concatenate([b.t_s for b in run]))
        assert np.array_equal(a, np.concatenate([b.accel_mps2 for b in run]))
