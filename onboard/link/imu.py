"""Per-sample HIGHRES_IMU (an autopilot's IMU, <= 1 kHz) -> SampleBatch, for lower-rate probes.

Sign: the project's ``accel_mps2`` is the specific force along the probe axis, positive toward the
tail (+g at rest upright). HIGHRES_IMU is in the FRD body frame, so a level vehicle at rest reads
zacc = -g. A probe whose nose points along body +z (down) therefore needs ``sign = -1`` on axis "z"
(the default); a probe mounted nose-up, or along x/y, needs its own axis and sign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from onboard.errors import ConfigError
from onboard.samples import SampleBatch

_ACCEL_FIELD = {"x": "xacc", "y": "yacc", "z": "zacc"}
# HIGHRES_IMU_UPDATED_FLAGS bits of xacc, yacc, zacc.
_UPDATED_BIT = {"x": 1, "y": 2, "z": 4}


def _check_axis(axis: str) -> None:
    if axis not in _ACCEL_FIELD:
        raise ConfigError("axis", f"must be one of x, y, z, got {axis!r}")


def highres_imu_to_sample(
    msg: Any, axis: str, instance: int, sign: float = -1.0
) -> tuple[int, float] | None:
    """(time_usec, accel_mps2) of one HIGHRES_IMU along ``axis`` for IMU ``instance`` (the
    message's ``id``), times ``sign``; None if the message is another IMU's, its
    ``fields_updated`` bit for that axis is clear, or the value is not finite.
    """
    _check_axis(axis)
    if int(getattr(msg, "id", 0)) != instance:
        return None
    if not int(msg.fields_updated) & _UPDATED_BIT[axis]:
        return None
    value = float(getattr(msg, _ACCEL_FIELD[axis]))
    if not math.isfinite(value):
        return None
    return int(msg.time_usec), sign * value


@dataclass(frozen=True, slots=True)
class ImuConfig:
    """How to read HIGHRES_IMU: nominal ``rate_hz``, ``axis`` and ``sign`` (see module doc), IMU
    ``instance``, ``scale_mps2`` per int16 count, and ``batch_len`` samples per batch."""

    rate_hz: float = 1000.0
    axis: str = "z"
    instance: int = 0
    sign: float = -1.0
    scale_mps2: float = 0.01
    batch_len: int = 100

    def __post_init__(self) -> None:
        _check_axis(self.axis)
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 1000.0):
            raise ConfigError("rate_hz", f"HIGHRES_IMU mode needs 0 < rate <= 1000 Hz, got {self.rate_hz}")
        if self.sign not in (1.0, -1.0):
            raise ConfigError("sign", f"must be +1 or -1, got {self.sign}")
        if not (math.isfinite(self.scale_mps2) and self.scale_mps2 > 0):
            raise ConfigError("scale_mps2", f"must be > 0, got {self.scale_mps2}")
        if not 1 <= self.batch_len <= 10_000:
            raise ConfigError("batch_len", f"must be 1..10000, got {self.batch_len}")
        if not 0 <= self.instance <= 255:
            raise ConfigError("instance", f"must be 0..255, got {self.instance}")


class HighresImuAssembler:
    """Collects per-sample HIGHRES_IMU into SampleBatch objects of ``batch_len`` samples.

    A batch holds samples on the nominal time grid ``t_first + i / rate``. A sample more than half
    a period off the grid (a lost sample, a clock step) closes the batch and starts a new one at
    its own time, so ingest sees the gap in ``t_first_us``. Samples not after the previous one are
    dropped (duplicates). Values are quantised to int16 counts of ``scale_mps2`` (clipped at
    +-32767). ``seq`` counts batches, mod 2**16. ``stats`` counts ignored, stale, clipped samples.
    """

    def __init__(self, config: ImuConfig | None = None) -> None:
        self.config = config or ImuConfig()
        self._period_us = 1e6 / self.config.rate_hz
        self._values: list[float] = []
        self._t_first_us = 0
        self._t_last_us = -1
        self._system_id = 0
        self._recv_time_s = 0.0
        self._seq = 0
        self.stats: dict[str, int] = dict.fromkeys(
            ("samples", "ignored", "stale", "clipped", "breaks"), 0
        )

    def push(self, msg: Any, recv_time_s: float) -> list[SampleBatch]:
        """Add one HIGHRES_IMU message; return the batches it completed (0, 1 or 2)."""
        cfg = self.config
        sample = highres_imu_to_sample(msg, cfg.axis, cfg.instance, cfg.sign)
        if sample is None:
            self.stats["ignored"] += 1
            return []
        t_us, accel = sample
        if t_us <= self._t_last_us:
            self.stats["stale"] += 1
            return []
        out: list[SampleBatch] = []
        system_id = int(msg.get_srcSystem())
        if self._values:
            predicted = self._t_first_us + len(self._values) * self._period_us
            if abs(t_us - predicted) > 0.5 * self._period_us or system_id != self._system_id:
                self.stats["breaks"] += 1
                done = self.flush()
                if done is not None:
                    out.append(done)
        if not self._values:
            self._t_first_us = t_us
            self._system_id = system_id
        self._values.append(accel)
        self._t_last_us = t_us
        self._recv_time_s = recv_time_s
        self.stats["samples"] += 1
        if len(self._values) >= cfg.batch_len:
            done = self.flush()
            if done is not None:
                out.append(done)
        return out

    def flush(self) -> SampleBatch | None:
        """The samples collected so far as a (short) batch, or None if there are none."""
        if not self._values:
            return None
        cfg = self.config
        raw = np.rint(np.asarray(self._values, dtype=np.float64) / cfg.scale_mps2)
        clipped = np.abs(raw) > 32767
        self.stats["clipped"] += int(clipped.sum())
        counts = np.clip(raw, -32767, 32767).astype(np.int16)
        batch = SampleBatch(
            t_first_us=self._t_first_us,
            seq=self._seq,
            rate_hz=cfg.rate_hz,
            scale_mps2=cfg.scale_mps2,
            counts=counts,
            recv_time_s=self._recv_time_s,
            system_id=self._system_id,
        )
        self._seq = (self._seq + 1) % 65536
        self._values = []
        return batch
