"""Sample batches as they arrive (duplicated, reordered, lost) -> batches in stream order (pure).

A small reorder window by batch ``seq`` (mod 2**16) puts late batches back in place; duplicates and
batches too late to place are dropped and counted; lost batches are counted as missing samples
from the jump in sensor time (the released batches keep their real time stamps, so the detector
and the analysis see the gap and flag ``samples_missing``). Batches whose rate or scale is absurd,
or whose time goes backwards without the board's TIME_RESYNC flag, are dropped and counted by
reason. Every structure is bounded: the window, the set of recent seqs.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass, field

from onboard.errors import ConfigError
from onboard.samples import SampleBatch

SEQ_MOD = 65536
#: A seq this far ahead of the expected one is a board restart, not a loss.
_RESTART_JUMP = 4096
_RECENT = 256

#: Drop reasons counted in IngestStats.dropped.
DROP_REASONS = ("duplicate", "late", "bad_rate", "bad_scale", "time_backwards")


@dataclass(frozen=True, slots=True)
class IngestConfig:
    """``window`` batches held to reorder, at most ``max_hold_s`` (receiver clock, s) before a
    missing batch is declared lost; plausible ``rate_hz`` and ``|scale_mps2|`` (m/s^2 per count)
    ranges."""

    window: int = 8
    max_hold_s: float = 0.05
    min_rate_hz: float = 10.0
    max_rate_hz: float = 200_000.0
    max_abs_scale_mps2: float = 10.0
    #: No accelerometer resolves 10 nano-g; a smaller LSB is a corrupt or forged frame.
    min_abs_scale_mps2: float = 1e-7

    def __post_init__(self) -> None:
        if not 1 <= self.window <= 1024:
            raise ConfigError("window", f"must be 1..1024 batches, got {self.window}")
        if not (math.isfinite(self.max_hold_s) and 0 <= self.max_hold_s <= 5):
            raise ConfigError("max_hold_s", f"must be within [0, 5] s, got {self.max_hold_s}")

    def implausible(self, rate_hz: float, scale_mps2: float) -> str:
        """The drop reason of a batch with this rate and scale ("bad_rate", "bad_scale"), or ""."""
        if not (math.isfinite(rate_hz) and self.min_rate_hz <= rate_hz <= self.max_rate_hz):
            return "bad_rate"
        s = abs(scale_mps2)
        if not (math.isfinite(s) and self.min_abs_scale_mps2 <= s <= self.max_abs_scale_mps2):
            return "bad_scale"
        return ""


@dataclass(slots=True)
class IngestStats:
    """Counters since start: batches and samples released, samples lost in gaps, resyncs (board
    restarts or TIME_RESYNC), and dropped batches by reason."""

    batches: int = 0
    samples: int = 0
    samples_lost: int = 0
    resyncs: int = 0
    dropped: dict[str, int] = field(default_factory=lambda: dict.fromkeys(DROP_REASONS, 0))

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


class Ingest:
    """Feed every received batch to :meth:`push`, call :meth:`poll` now and then; both return
    the batches now ready, in stream order."""

    def __init__(self, config: IngestConfig | None = None, stats: IngestStats | None = None) -> None:
        self.config = config or IngestConfig()
        self.stats = stats if stats is not None else IngestStats()  # kept over a restart
        self._expected: int | None = None  # seq of the next batch to release
        self._pending: dict[int, SampleBatch] = {}
        self._end_us: float | None = None  # sensor time just after the last released sample
        self._rate_hz = math.nan
        # seq -> when it was last seen (count of seqs seen): seen among the last _RECENT or not
        self._seen_at = array("q", [-_RECENT]) * SEQ_MOD  # flat: no int object per slot
        self._seen = 0
        self._ok_rate = self._ok_scale = math.nan  # of the last batch that passed the checks
        self._late_run = 0  # consecutive batches too late to place (many: a restart)
        self._back_run = 0  # consecutive batches going back in time (many: a clock step)

    @property
    def pending(self) -> int:
        """Batches held in the reorder window."""
        return len(self._pending)

    def push(self, batch: SampleBatch, resync: bool = False) -> list[SampleBatch]:
        """Take one batch (``resync``: the board set TIME_RESYNC); return the batches released."""
        seq = batch.seq % SEQ_MOD
        rate, s = batch.rate_hz, batch.scale_mps2
        if (seq == self._expected and batch.t_first_us == self._end_us and rate == self._rate_hz
                and s == self._ok_scale and not resync and not self._pending):
            # the usual batch: next in line, starting where the last one ended, at its rate and
            # an accepted scale; what _release would do, without its checks
            self._late_run = self._back_run = 0
            self._expected = (seq + 1) % SEQ_MOD
            self._seen += 1
            self._seen_at[seq] = self._seen
            n = batch.counts.size
            self._end_us = batch.t_first_us + n * 1e6 / rate
            st = self.stats
            st.batches += 1
            st.samples += n
            return [batch]
        cfg = self.config
        if rate != self._ok_rate or s != self._ok_scale:
            reason = cfg.implausible(rate, s)
            if reason:
                return self._drop(reason)
            self._ok_rate, self._ok_scale = rate, s
        if resync:
            out = self._release_all()
            self._restart(seq)
            return out + self._release(batch, resync=True)
        if self._expected is None:
            self._restart(seq)
        assert self._expected is not None
        if seq == self._expected and not self._pending:  # the usual case: next in line
            self._late_run = 0
            self._expected = (seq + 1) % SEQ_MOD
            return self._release(batch, resync=False)
        ahead = (seq - self._expected) % SEQ_MOD
        behind = ahead >= SEQ_MOD // 2
        if seq in self._pending or (behind and self._seen - self._seen_at[seq] < _RECENT):
            return self._drop("duplicate")
        if behind:
            self._late_run += 1
            if self._late_run <= 2 * cfg.window:
                return self._drop("late")
        self._late_run = 0
        if behind or ahead >= _RESTART_JUMP:  # the board restarted its numbering
            out = self._release_all()
            self._restart(seq)
            self.stats.resyncs += 1
            return out + self._release(batch, resync=True)
        self._pending[seq] = batch
        out = self._release_ready()
        while len(self._pending) > cfg.window:  # the gap will not fill: give it up
            out += self._skip_gap()
        return out

    def push_many(self, batches: list[SampleBatch]) -> list[SampleBatch]:
        """:meth:`push` of each batch in turn (none with TIME_RESYNC); the batches released. Runs
        of usual batches (next in line, nothing held, the last one's rate and accepted scale,
        starting where it ended) are taken with the state in locals: a loop iteration of the
        service brings hundreds of them."""
        out: list[SampleBatch] = []
        i, n = 0, len(batches)
        seen_at, st = self._seen_at, self.stats
        while i < n:
            j = i
            if not self._pending:
                exp, end_us, rate, scale = self._expected, self._end_us, self._rate_hz, self._ok_scale
                seen, samples = self._seen, 0
                while j < n:
                    b = batches[j]
                    seq = b.seq % SEQ_MOD
                    if seq != exp or b.t_first_us != end_us or b.rate_hz != rate or b.scale_mps2 != scale:
                        break
                    exp = (seq + 1) % SEQ_MOD
                    seen += 1
                    seen_at[seq] = seen
                    k = b.counts.size
                    end_us = b.t_first_us + k * 1e6 / rate
                    samples += k
                    j += 1
                if j > i:  # what push's usual-batch branch does, once for the run
                    self._late_run = self._back_run = 0
                    self._expected, self._end_us, self._seen = exp, end_us, seen
                    st.batches += j - i
                    st.samples += samples
                    out += batches[i:j]
            if j < n:
                out += self.push(batches[j])
                j += 1
            i = j
        return out

    def poll(self, now_s: float) -> list[SampleBatch]:
        """Release what waits behind a gap held longer than ``max_hold_s`` (receiver clock)."""
        out: list[SampleBatch] = []
        while self._pending:
            oldest = min(b.recv_time_s for b in self._pending.values())
            if now_s - oldest < self.config.max_hold_s:
                break
            out += self._skip_gap()
        return out

    def flush(self) -> list[SampleBatch]:
        """Release everything held (end of the stream)."""
        return self._release_all()

    # -- internals -------------------------------------------------------------------------------

    def _drop(self, reason: str) -> list[SampleBatch]:
        self.stats.dropped[reason] += 1
        return []

    def _restart(self, seq: int) -> None:
        self._expected = seq

    def _release_ready(self) -> list[SampleBatch]:
        out: list[SampleBatch] = []
        while self._expected is not None and self._expected in self._pending:
            b = self._pending.pop(self._expected)
            self._expected = (self._expected + 1) % SEQ_MOD
            out += self._release(b, resync=False)
        return out

    def _skip_gap(self) -> list[SampleBatch]:
        """Give up on the missing seqs before the first held one; release from there."""
        assert self._expected is not None
        exp = self._expected
        first = min(self._pending, key=lambda q: (q - exp) % SEQ_MOD)
        self._expected = first
        return self._release_ready()

    def _release_all(self) -> list[SampleBatch]:
        out: list[SampleBatch] = []
        while self._pending:
            out += self._skip_gap()
        return out

    def _remember(self, seq: int) -> None:
        self._seen += 1
        self._seen_at[seq] = self._seen

    def _release(self, b: SampleBatch, resync: bool) -> list[SampleBatch]:
        n = int(b.counts.size)
        end_us = b.t_first_us + n * 1e6 / b.rate_hz
        if self._end_us is not None and not resync:
            if math.isfinite(self._rate_hz) and abs(b.rate_hz - self._rate_hz) > 1e-6 * self._rate_hz:
                self.stats.resyncs += 1  # a new rate: a new stream (times are still honest)
            else:
                gap = round((b.t_first_us - self._end_us) * b.rate_hz / 1e6)
                if gap < 0 and self._back_run < self.config.window:
                    self._back_run += 1
                    self._remember(b.seq % SEQ_MOD)
                    return self._drop("time_backwards")
                if gap < 0:  # the clock stepped back for good (no TIME_RESYNC): follow it
                    self.stats.resyncs += 1
                else:
                    self.stats.samples_lost += gap
        elif resync and self._end_us is not None:
            self.stats.resyncs += 1
        self._back_run = 0
        self._remember(b.seq % SEQ_MOD)
        self._end_us = end_us
        self._rate_hz = b.rate_hz
        self.stats.batches += 1
        self.stats.samples += n
        return [b]
