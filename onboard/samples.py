"""A batch of accelerometer samples as the probe board sends it (the wire's unit of ingest)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, slots=True)
class SampleBatch:
    """Consecutive samples from one sensor.

    ``t_first_us`` is the sensor time of the first sample (us), ``seq`` the batch sequence number
    (wraps at 2**16 on the wire), ``rate_hz`` the sample rate, ``scale_mps2`` the value of one count
    (m/s^2 per LSB) and ``counts`` the raw int16 samples. ``recv_time_s`` is when the batch arrived
    (receiver's clock, s), ``system_id`` the sending MAVLink system, ``sensor_id`` the range (the
    board's accelerometer) it came from.
    """

    t_first_us: int
    seq: int
    rate_hz: float
    scale_mps2: float
    counts: NDArray[np.int16]
    recv_time_s: float = 0.0
    system_id: int = 0
    sensor_id: int = 0

    @property
    def accel_mps2(self) -> NDArray[np.float64]:
        return self.counts.astype(np.float64) * self.scale_mps2

    @property
    def t_s(self) -> NDArray[np.float64]:
        """Sensor time of each sample (s)."""
        return self.t_first_us * 1e-6 + np.arange(self.counts.size) / self.rate_hz


_new = object.__new__
_SET = tuple(getattr(SampleBatch, name).__set__ for name in SampleBatch.__slots__)


def new_batch(t_first_us: int, seq: int, rate_hz: float, scale_mps2: float, counts: NDArray[np.int16],
              recv_time_s: float, system_id: int, sensor_id: int) -> SampleBatch:
    """``SampleBatch(...)`` with every field given, at half the cost: the stream makes one per
    received frame, and the frozen dataclass's ``__init__`` goes through ``object.__setattr__``
    for each field where this sets the slots directly (tests/test_service_ingest.py: equal)."""
    b = _new(SampleBatch)
    s0, s1, s2, s3, s4, s5, s6, s7 = _SET
    s0(b, t_first_us)
    s1(b, seq)
    s2(b, rate_hz)
    s3(b, scale_mps2)
    s4(b, counts)
    s5(b, recv_time_s)
    s6(b, system_id)
    s7(b, sensor_id)
    return b


@lru_cache(maxsize=16)
def _offsets_s(n: int, rate_hz: float) -> NDArray[np.float64]:
    """``np.arange(n) / rate_hz``: the same for every batch of a stream (read only)."""
    out = np.arange(n) / rate_hz
    out.flags.writeable = False
    return out


def batches_to_arrays(
    batches: Sequence[SampleBatch],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sensor time (s) and specific force (m/s^2) of every sample of ``batches``, in order:
    exactly ``concatenate([b.t_s ...])`` and ``concatenate([b.accel_mps2 ...])``, but with a few
    array operations for the whole run instead of two per batch."""
    if len(batches) == 1:
        return batches[0].t_s, batches[0].accel_mps2
    if not batches:
        return np.empty(0), np.empty(0)
    first_s = np.array([b.t_first_us for b in batches], dtype=np.float64) * 1e-6
    counts = np.concatenate([b.counts for b in batches])
    b0 = batches[0]
    n0, rate0, scale0 = b0.counts.size, b0.rate_hz, b0.scale_mps2
    if counts.size == n0 * len(batches) and all(
        b.counts.size == n0 and b.rate_hz == rate0 and b.scale_mps2 == scale0 for b in batches
    ):  # the usual run: full batches of one rate and scale
        t = (first_s[:, None] + _offsets_s(n0, rate0)).ravel()
        return t, counts * scale0
    sizes = np.array([b.counts.size for b in batches])
    rate = np.array([b.rate_hz for b in batches], dtype=np.float64)
    scale = np.array([b.scale_mps2 for b in batches], dtype=np.float64)
    index = np.arange(counts.size) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    t = np.repeat(first_s, sizes) + index / np.repeat(rate, sizes)
    return t, counts * np.repeat(scale, sizes)
