"""What the 90 % intervals carry besides the sensor noise: the probe constants and the gain known only
approximately, and the kinematics' own uncertainty (pure).

The inversion takes mu (probe/soil friction), K0 (lateral-pressure ratio) and the accelerometer gain as
known. In practice mu and K0 are known to about 20 % and a gain to about 1 % (1 sd, relative): a probe
file may give its own figures (``friction_coefficient_uncertainty``, ``k0_uncertainty``,
``gain_uncertainty``). Each is propagated by one more quick fit with that constant moved by its sd (a
linear, first-order propagation: sigma_theta = |theta(c + sd) - theta(c)|), and the results are added in
quadrature to each side of the statistical interval.

Impact velocity and depth come from integrating the trace back from the rest. Their sd combines the
bias estimate's error (its sd times the integration time, and half its square for the depth), the
integrated white noise, the contact time's sd (depth only: speed barely changes at contact), the gain,
and a processing floor (anti-alias filter, sampling of the onset) measured on the validation set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard.errors import ConfigError

Z90 = 1.6449  # two-sided 90 % normal quantile

#: What the processing chain leaves in the impact velocity and depth even at a high signal-to-noise
#: ratio (unknown anti-alias filter delay, onset sampling): relative sd, measured on validation/set.
FLOOR_V_REL = 0.0008
FLOOR_Z_REL = 0.0015


#: A stated sensor delay longer than this (s) is a unit error, not a filter (a 10 Hz corner).
MAX_SENSOR_DELAY_S = 0.02


@dataclass(frozen=True, slots=True)
class ConstantsUncertainty:
    """What the probe file states about the constants the analysis takes as known: relative 1-sd
    uncertainty (dimensionless) of mu and K0 (a lognormal sd, known to a factor exp(sd)) and of
    the gain (a normal one); and the sensor chain's delay where its datasheet gives it
    (``sensor_delay_s``, s: the anti-alias filter's group delay, the reading lagging the motion by
    as much; None when unknown)."""

    friction_rel: float = 0.2
    k0_rel: float = 0.2
    gain_rel: float = 0.01
    sensor_delay_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("friction_rel", "k0_rel", "gain_rel"):
            val = getattr(self, name)
            if not (math.isfinite(val) and 0.0 <= val <= 1.0):
                raise ConfigError(name, f"must be a relative uncertainty in [0, 1], got {val!r}")
        d = self.sensor_delay_s
        if d is not None and not (math.isfinite(d) and 0.0 <= d <= MAX_SENSOR_DELAY_S):
            raise ConfigError("sensor_delay_s",
                              f"must be a delay in [0, {MAX_SENSOR_DELAY_S}] s, got {d!r}")


@dataclass(frozen=True, slots=True)
class KinematicSpread:
    """1-sd uncertainty of the measured kinematics (SI)."""

    impact_velocity_mps: float
    penetration_depth_m: float
    t_contact_s: float


def kinematic_spread(v0_mps: float, depth_m: float, duration_s: float, contact_sd_s: float,
                     bias_sd_mps2: float, noise_mps2: float, dt_s: float, gain_rel: float,
                     corr_samples: float = 4.0) -> KinematicSpread:
    """The sd of the impact velocity and depth from the sources listed in the module docstring.

    ``duration_s``: contact to the end of the integration (the stop plus the rest used); ``noise_mps2``
    the white noise per sample, ``corr_samples`` its correlation length in samples (band-limited)."""
    n = max(duration_s / max(dt_s, 1e-9), 1.0)
    v_noise = noise_mps2 * dt_s * math.sqrt(n * corr_samples)
    v_bias = bias_sd_mps2 * duration_s
    sd_v = math.sqrt(v_noise**2 + v_bias**2 + (gain_rel * v0_mps) ** 2 + (FLOOR_V_REL * v0_mps) ** 2)
    z_noise = v_noise * duration_s / math.sqrt(3.0)
    z_bias = 0.5 * bias_sd_mps2 * duration_s**2
    sd_z = math.sqrt(z_noise**2 + z_bias**2 + (gain_rel * depth_m) ** 2 + (v0_mps * contact_sd_s) ** 2
                     + (FLOOR_Z_REL * depth_m) ** 2)
    return KinematicSpread(sd_v, sd_z, contact_sd_s)


def widen(intervals: dict[str, list[float]], values: dict[str, float], extra_sd: dict[str, float]
          ) -> dict[str, list[float]]:
    """Each interval [lo, hi] around ``values[name]`` widened on both sides by Z90 x ``extra_sd[name]``
    in quadrature (an interval missing so far is made from the sd alone). Non-negative quantities stay
    non-negative."""
    out = {k: list(v) for k, v in intervals.items()}
    for name, sd in extra_sd.items():
        c = values.get(name)
        if c is None or not (math.isfinite(c) and math.isfinite(sd)):
            continue
        lo, hi = out.get(name, [c, c])
        h = Z90 * abs(sd)
        new_lo = c - math.hypot(max(c - lo, 0.0), h)
        new_hi = c + math.hypot(max(hi - c, 0.0), h)
        if name != "t_contact_s":
            new_lo = max(new_lo, 0.0)
        if name == "phi_deg":
            new_hi = min(new_hi, 90.0)
        out[name] = [new_lo, new_hi]
    return out


def combine_sd(*deltas: dict[str, float]) -> dict[str, float]:
    """Quadrature sum, name by name, of first-order changes (one dict per perturbed constant)."""
    out: dict[str, float] = {}
    for d in deltas:
        for k, v in d.items():
            if math.isfinite(v):
                out[k] = math.hypot(out.get(k, 0.0), v)
    return out
