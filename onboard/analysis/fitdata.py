"""The measured penetration prepared for the inversion: full rate where the first milliseconds set beta,
block averages where the trace is smooth (pure)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.result import Kinematics
from onboard.physics.params import Probe

FloatArray = NDArray[np.float64]

#: Cap on the number of fit points after the cone is buried (block averages beyond it).
MAX_SMOOTH_POINTS = 250


@dataclass(frozen=True, slots=True)
class FitData:
    """Fit points: time from contact (s), depth (m), speed (m/s), soil specific force (m/s^2) and the
    number of raw samples behind each point (its weight: a block mean has 1/n of the noise variance)."""

    t_s: FloatArray
    depth_m: FloatArray
    v_mps: FloatArray
    accel_mps2: FloatArray
    weight: FloatArray
    a_smooth_mps2: FloatArray  # a low-noise estimate of the specific force, for the added-mass term
    #: the reading's share that is not the soil's (m/s^2): under water the water's (buoyancy, drag,
    #: its added mass), after a steady descent in air the brake's; the probe's dv/dt is
    #: g - (soil share + this). None where the reading is the soil's alone (a free fall in air)
    fluid_mps2: FloatArray | None = None

    @property
    def n_raw(self) -> float:
        return float(np.sum(self.weight))

    def scaled(self, factor: float) -> FitData:
        """The fit points of the same measurement read through a gain ``factor`` times this one's:
        specific force, speed and depth times it (first order: the weight's share of the speed is
        not rescaled), the times and weights as they are."""
        f = self.fluid_mps2
        return FitData(self.t_s, self.depth_m * factor, self.v_mps * factor,
                       self.accel_mps2 * factor, self.weight, self.a_smooth_mps2 * factor,
                       f * factor if f is not None else None)


def _block_mean(x: FloatArray, k: int) -> FloatArray:
    n = (x.size // k) * k
    head = x[:n].reshape(-1, k).mean(axis=1)
    return np.append(head, x[n:].mean()) if x.size > n else head


def prepare(kin: Kinematics, probe: Probe, soil_accel_mps2: FloatArray,
            exclude: NDArray[np.bool_] | None = None, fluid_mps2: FloatArray | None = None) -> FitData:
    """Fit points from contact to just before the stop; ``soil_accel_mps2`` is the soil's share of
    the measured specific force on the kinematics grid (the same as kin.accel_mps2 in free fall).
    ``exclude`` marks samples to leave out (grain-contact spikes, for a fit of the matrix).
    ``fluid_mps2``: the reading's share that is not the soil's on the same grid (the water's, or
    a steady descent's brake in air; None where the soil's is the whole reading)."""
    t, z, v, a = kin.t_s, kin.depth_m, kin.v_mps, soil_accel_mps2
    # Leave out the last instants: at the stop the force drops to the static hold.
    keep = v > 0.01 * float(v[0])
    keep[0] = False  # t = 0 is interpolated, not a sample
    if exclude is not None:
        keep &= ~exclude
    t, z, v, a = t[keep], z[keep], v[keep], a[keep]
    fl = fluid_mps2[keep] if fluid_mps2 is not None else None
    z_fine = 1.5 * probe.cone_length_m / math.cos(probe.theta_rad) ** 2
    n_fine = int(np.searchsorted(z, z_fine))
    rest = t.size - n_fine
    k = max(1, math.ceil(rest / MAX_SMOOTH_POINTS))
    parts = [(t[:n_fine], z[:n_fine], v[:n_fine], a[:n_fine], np.ones(n_fine))]
    if rest > 0:
        sl = slice(n_fine, None)
        w = np.full(math.ceil(rest / k), float(k))
        w[-1] = rest - k * (w.size - 1)
        parts.append((_block_mean(t[sl], k), _block_mean(z[sl], k), _block_mean(v[sl], k),
                      _block_mean(a[sl], k), w))
    tt, zz, vv, aa, ww = (np.concatenate([p[i] for p in parts]) for i in range(5))
    # smoothing over ~0.3 ms keeps the cone-entry rise and takes most noise out of dv/dt
    dt = float(np.median(np.diff(kin.t_s))) if kin.t_s.size > 2 else 1e-4
    win = max(1, int(round(0.0003 / dt)) | 1)
    sm = aa.copy()
    if n_fine > 2 * win:
        h = win // 2
        sm[h:n_fine - h] = np.convolve(aa[:n_fine], np.ones(win) / win, mode="valid")
    fluid = None
    if fl is not None:
        head = [fl[:n_fine]] + ([_block_mean(fl[n_fine:], k)] if rest > 0 else [])
        fluid = np.concatenate(head)
    return FitData(tt, zz, vv, aa, ww, sm, fluid)
