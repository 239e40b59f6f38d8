"""Ingest: sample batches duplicated, reordered, lost, wrapping -> one ordered, gap-aware stream."""

from __future__ import annotations

import numpy as np

from onboard.samples import SampleBatch
from onboard.service.ingest import SEQ_MOD, Ingest, IngestConfig

RATE = 10_000.0
N = 100


def batch(seq: int, index: int | None = None, n: int = N, recv: float = 0.0, rate: float = RATE,
          scale: float = 0.01) -> SampleBatch:
    """Batch ``seq`` whose first sample is stream sample ``index`` (default seq * n)."""
    i = seq * n if index is None else index
    return SampleBatch(t_first_us=round(1_000_000 + i * 1e6 / RATE), seq=seq % SEQ_MOD, rate_hz=rate,
                       scale_mps2=scale, counts=np.full(n, seq % 1000, dtype=np.int16),
                       recv_time_s=recv)


def seqs(out: list[SampleBatch]) -> list[int]:
    return [b.seq for b in out]


def test_in_order_stream_passes_straight_through() -> None:
    ing = Ingest()
    out = [b for s in range(20) for b in ing.push(batch(s))]
    assert seqs(out) == list(range(20))
    assert (ing.stats.samples, ing.stats.samples_lost, ing.stats.dropped_total) == (20 * N, 0, 0)


def test_reordered_batches_come_out_in_order() -> None:
    ing = Ingest()
    order = [0, 1, 3, 2, 4, 7, 5, 6, 8]
    out = [b for s in order for b in ing.push(batch(s))]
    assert seqs(out) == list(range(9))
    assert ing.stats.samples_lost == 0 and ing.pending == 0


def test_duplicates_are_dropped_and_counted() -> None:
    ing = Ingest()
    order = [0, 1, 1, 2, 0, 3, 3]
    out = [b for s in order for b in ing.push(batch(s))]
    assert seqs(out) == [0, 1, 2, 3]
    assert ing.stats.dropped["duplicate"] == 3


def test_duplicate_of_a_held_batch_is_dropped() -> None:
    ing = Ingest()
    out = [b for s in (0, 2, 2, 1) for b in ing.push(batch(s))]
    assert seqs(out) == [0, 1, 2]
    assert ing.stats.dropped["duplicate"] == 1


def test_lost_batch_counted_as_missing_samples_once_the_window_fills() -> None:
    ing = Ingest(IngestConfig(window=4))
    out = [b for s in [0, 1, *range(3, 9)] for b in ing.push(batch(s))]
    # 3..6 wait for 2; the fifth held batch (7) overflows the window: 2 is given up
    assert seqs(out) == [0, 1, *range(3, 9)]
    assert ing.flush() == []
    assert ing.stats.samples_lost == N
    # the real time stamps are kept: the gap is visible downstream
    assert out[2].t_first_us - out[1].t_first_us == round(2 * N * 1e6 / RATE)


def test_a_gap_is_given_up_after_max_hold() -> None:
    ing = Ingest(IngestConfig(window=8, max_hold_s=0.05))
    out = ing.push(batch(0, recv=1.0)) + ing.push(batch(2, recv=1.0))
    assert seqs(out) == [0]
    assert ing.poll(1.02) == []
    assert seqs(ing.poll(1.06)) == [2]
    assert ing.stats.samples_lost == N


def test_late_batch_after_the_gap_was_given_up_is_dropped() -> None:
    ing = Ingest(IngestConfig(window=2))
    out = [b for s in (0, 2, 3, 4, 1) for b in ing.push(batch(s))]
    assert 1 not in seqs(out)
    assert ing.stats.dropped["late"] == 1
    assert ing.stats.samples_lost == N


def test_seq_wraps_at_2_16() -> None:
    ing = Ingest()
    start = SEQ_MOD - 3
    order = [start, start + 1, start + 3, start + 2, start + 4, start + 5]  # crosses 65535 -> 0
    out = [b for s in order for b in ing.push(batch(s, index=(s - start) * N))]
    assert seqs(out) == [(start + k) % SEQ_MOD for k in range(6)]
    assert ing.stats.samples_lost == 0 and ing.stats.dropped_total == 0


def test_partial_batches_and_time_gap_without_seq_gap() -> None:
    ing = Ingest()
    out = ing.push(batch(0, index=0, n=115)) + ing.push(batch(1, index=115, n=40))
    out += ing.push(batch(2, index=115 + 40 + 25, n=115))  # the board lost 25 samples itself
    assert seqs(out) == [0, 1, 2]
    assert ing.stats.samples_lost == 25


def test_absurd_values_are_dropped_by_reason() -> None:
    ing = Ingest()
    ing.push(batch(0))
    assert ing.push(batch(1, rate=float("nan"))) == []
    assert ing.push(batch(1, rate=1e9)) == []
    assert ing.push(batch(1, scale=float("inf"))) == []
    assert ing.push(batch(1, scale=0.0)) == []
    assert ing.stats.dropped["bad_rate"] == 2 and ing.stats.dropped["bad_scale"] == 2
    assert seqs(ing.push(batch(1))) == [1]


def test_time_going_backwards_is_dropped_unless_resync() -> None:
    ing = Ingest()
    ing.push(batch(0, index=1000))
    assert ing.push(batch(1, index=500)) == []
    assert ing.stats.dropped["time_backwards"] == 1
    assert seqs(ing.push(batch(2, index=0), resync=True)) == [2]
    assert ing.stats.resyncs == 1 and ing.stats.samples_lost == 0


def test_board_restart_with_small_seq_is_followed() -> None:
    ing = Ingest(IngestConfig(window=4))
    for s in range(5000, 5010):
        ing.push(batch(s, index=(s - 5000) * N))
    out: list[SampleBatch] = []
    for s in range(0, 20):  # the board restarted: seq from 0, time from its new start
        out += ing.push(batch(s, index=10 * N + s * N))
    assert out and seqs(out)[-1] == 19
    assert ing.stats.resyncs >= 1


def test_memory_stays_bounded() -> None:
    ing = Ingest(IngestConfig(window=8))
    rng = np.random.default_rng(1)
    for s in rng.permutation(5000):
        ing.push(batch(int(s)))
    assert ing.pending <= 8
    assert len(ing._seen_at) == 65536  # noqa: SLF001 - one slot per seq, whatever arrives


def test_duplicates_are_recognised_for_the_last_256_batches_only() -> None:
    ing = Ingest()
    for s in range(300):
        ing.push(batch(s))
    ing.push(batch(300 - 256))  # the oldest seq still remembered
    assert ing.stats.dropped["duplicate"] == 1
    ing.push(batch(300 - 257))  # forgotten: just late
    assert (ing.stats.dropped["duplicate"], ing.stats.dropped["late"]) == (1, 1)


def test_a_new_rate_or_scale_is_checked_again() -> None:
    ing = Ingest()
    assert seqs(ing.push(batch(0))) == [0]
    assert ing.push(batch(1, scale=0.0)) == [] and ing.stats.dropped["bad_scale"] == 1
    assert ing.push(batch(1, rate=1e9)) == [] and ing.stats.dropped["bad_rate"] == 1
    assert seqs(ing.push(batch(1))) == [1]
