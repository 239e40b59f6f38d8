"""A batch of accelerometer samples as the probe board sends it (the wire's unit of ingest)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, slots=True)
class SampleBatch:
    """Consecutive samples from one sensor.

    ``t_first_us`` is the sensor time of the first sample (us), ``seq`` the batch sequence number
    (wraps at 2**16 on the wire), ``rate_hz`` the sample rate, ``scale_mps2`` the value of one count
    (m/s^2 per LSB) and ``counts`` the raw int16 samples. ``recv_time_s`` is when the batch arrived
    (receiver's clock, s), ``system_id`` the sending MAVLink system.
    """

    t_first_us: int
    seq: int
    rate_hz: float
    scale_mps2: float
    counts: NDArray[np.int16]
    recv_time_s: float = 0.0
    system_id: int = 0

    @property
    def accel_mps2(self) -> NDArray[np.float64]:
        return self.counts.astype(np.float64) * self.scale_mps2

    @property
    def t_s(self) -> NDArray[np.float64]:
        """Sensor time of each sample (s)."""
        return self.t_first_us * 1e-6 + np.arange(self.counts.size) / self.rate_hz
