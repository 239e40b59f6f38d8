"""This reference's own accelerometer chain, applied to the fine-step specific force.

anti-alias Butterworth (order 1 or 2, on the fine-step signal) -> decimation to fs -> gain ->
white noise -> bias -> quantisation (16 bits unless said) over +-full scale, which saturates at the
end codes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfilt

Arr = NDArray[np.float64]
G0_MPS2 = 9.80665


@dataclass(frozen=True, slots=True)
class SensorSpec:
    """fs_hz (10 or 20 kHz), aa_order and aa_fc_hz of the Butterworth, noise_rms_mps2, bias_mps2,
    full_scale_mps2 (+-), gain (true/nominal: 1 for the main set), decim_phase (fine samples
    before the first output sample)."""

    fs_hz: float
    aa_order: int
    aa_fc_hz: float
    noise_rms_mps2: float
    bias_mps2: float
    full_scale_mps2: float
    gain: float = 1.0
    decim_phase: int = 0
    bits: int = 16

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if d["bits"] == 16:  # the distribution's: the committed sets' truth files as they were
            del d["bits"]
        return d


def anti_alias(fine: Arr, dt_fine_s: float, spec: SensorSpec) -> Arr:
    """The analogue anti-alias filter, run on the fine-step signal from rest (the signal starts
    in free fall at 0, so a zero initial state is exact)."""
    sos = butter(spec.aa_order, spec.aa_fc_hz, btype="low", fs=1.0 / dt_fine_s, output="sos")
    return np.asarray(sosfilt(sos, fine), dtype=np.float64)


def decimation(dt_fine_s: float, fs_hz: float) -> int:
    d = round(1.0 / (fs_hz * dt_fine_s))
    if abs(d * dt_fine_s * fs_hz - 1.0) > 1e-9:
        raise ValueError(f"fine step {dt_fine_s} s does not divide the sample interval 1/{fs_hz} s")
    return d


def read_out(fine: Arr, dt_fine_s: float, spec: SensorSpec, noise_seed: int
             ) -> tuple[Arr, Arr, bool]:
    """(t_s, accel_mps2, clipped): the samples the ADC gives, times from the first fine step."""
    filt = anti_alias(fine, dt_fine_s, spec)
    d = decimation(dt_fine_s, spec.fs_hz)
    idx = np.arange(spec.decim_phase, fine.size, d)
    x = spec.gain * filt[idx]
    rng = np.random.default_rng(noise_seed)
    x = x + spec.noise_rms_mps2 * rng.standard_normal(x.size) + spec.bias_mps2
    codes = 1 << spec.bits
    lsb = 2 * spec.full_scale_mps2 / codes
    code = np.rint(x / lsb)
    clipped = bool(np.any(code >= codes // 2 - 1) or np.any(code <= -codes // 2))
    code = np.clip(code, -codes // 2, codes // 2 - 1)
    return idx.astype(np.float64) * dt_fine_s, np.asarray(code * lsb, dtype=np.float64), clipped
