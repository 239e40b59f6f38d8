"""Particle-contact impulses: the coarse grains the continuum model does not have.

The tip meets coarse grains one after the other along its path. Contact i starts at depth ``z_i`` and
lasts over a travel ``w_i`` (a fraction of the grain diameter ``d_i``). During it the grain (with the
bit of skeleton locked to it by force chains: an effective mass ``m_i``) is brought to the probe speed,
which adds the resistance

    F_i(z, v) = m_i v^2 / w_i * s((z - z_i) / w_i),   s(x) = (pi/2) sin(pi x) on [0, 1),

with unit-area shape s and m_i = k(f) rho_s pi d_i^3 / 6 (k: :func:`effective_mass_factor`). Its
impulse is m_i v (plastic impact of m_i on the probe) whatever the width; its peak
m_i v^2 pi / (2 w_i) grows with grain mass (d^3 / d) and speed squared. The force is part of the
dynamics (:mod:`sim_sitl.layered`), so integrating the trace still gives the true depth and speed.

Spacing: the mean distance along the path between contacts is ``d / f^(1/3)`` for a share ``f`` of
coarse grains (the mean inter-particle distance of a random packing: one grain per d^3/f of volume),
so a pure gravel (f = 1) gives one contact per grain diameter of advance, the time between peaks
d / v of Lorenz et al. (1994) re-plotted in the paper's Fig. 1e. Spacings and diameters are log-normal
with medians d / f^(1/3) and d (spacing clipped to [0.5, 2] x its median so that pulses never
overlap). Sources and limits: docs/synthetic-traces.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from onboard.errors import ConfigError
from onboard.units import RHO_SOLID_KGM3

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GrainModel:
    """Tuning of the contact model (dimensionless).

    ``mass_factor``: effective mass of a contact over the mass of one grain in a clast-supported
    gravel (force chains lock several grains to the one the tip hits; 10 gives spikes of the order of
    the mean deceleration for 15 mm gravel, as in the paper's Fig. 1d); see
    :func:`effective_mass_factor` for a share f < 1. ``width_ratio``: contact travel over the grain diameter.
    ``spacing_sigma`` and ``size_sigma``: log-normal spreads of the spacing and of the diameter.
    """

    mass_factor: float = 10.0
    width_ratio: float = 0.25
    spacing_sigma: float = 0.25
    size_sigma: float = 0.2

    def __post_init__(self) -> None:
        for name in ("mass_factor", "width_ratio", "spacing_sigma", "size_sigma"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0.0):
                raise ConfigError(name, f"must be a finite number >= 0, got {val!r}")
        if not 0.0 < self.width_ratio <= 0.4:
            # pulses must not overlap: the shortest spacing is half the median, >= 0.5 d
            raise ConfigError("width_ratio", f"must be in (0, 0.4], got {self.width_ratio!r}")


@dataclass(frozen=True, slots=True)
class GrainContacts:
    """Contacts along the path, sorted by depth: start depth (m), travel (m), effective mass (kg)."""

    z_m: FloatArray
    width_m: FloatArray
    mass_kg: FloatArray
    grain_size_m: FloatArray

    @property
    def count(self) -> int:
        return int(self.z_m.size)

    def impulse_per_speed_kg(self) -> FloatArray:
        """Impulse of each contact per unit probe speed (kg): the contact takes m_i v."""
        return self.mass_kg


def effective_mass_factor(grain_fraction: float, model: GrainModel) -> float:
    """Effective contact mass over one grain's mass: 1 + (mass_factor - 1) f^2.

    Force chains need grain-to-grain contacts, whose number per grain grows as f (and pairs as f^2):
    a clast-supported gravel (f = 1) pushes a locked cluster, a stone floating in a matrix
    (f ~ 0.3) mostly itself.
    """
    return 1.0 + (model.mass_factor - 1.0) * grain_fraction**2


def median_spacing_m(grain_size_m: float, grain_fraction: float) -> float:
    """Median distance along the path between two contacts (m)."""
    return float(grain_size_m / grain_fraction ** (1.0 / 3.0))


def grain_contacts(
    grain_size_m: float,
    grain_fraction: float,
    depth_max_m: float,
    rng: np.random.Generator,
    model: GrainModel | None = None,
) -> GrainContacts:
    """Draw the contacts met between the surface and ``depth_max_m`` (m)."""
    m = model if model is not None else GrainModel()
    lam = median_spacing_m(grain_size_m, grain_fraction)
    n = int(math.ceil(depth_max_m / (0.5 * lam))) + 2
    spacing = lam * np.clip(np.exp(m.spacing_sigma * rng.standard_normal(n)), 0.5, 2.0)
    size = grain_size_m * np.clip(np.exp(m.size_sigma * rng.standard_normal(n)), 0.5, 2.0)
    z = rng.uniform(0.0, lam) + np.concatenate(([0.0], np.cumsum(spacing[:-1])))
    # a big grain must not run into the next contact: cap its travel below the spacing after it
    width = np.minimum(m.width_ratio * size, 0.9 * spacing)
    mass = effective_mass_factor(grain_fraction, m) * RHO_SOLID_KGM3 * math.pi * size**3 / 6.0
    keep = z < depth_max_m
    return GrainContacts(z[keep], width[keep], mass[keep], size[keep])


def drag_coefficient_kgpm(z_m: FloatArray, contacts: GrainContacts) -> FloatArray:
    """C(z) (kg/m) at tip depths ``z_m``: the grain resistance is C(z) v^2 (N)."""
    z = np.asarray(z_m, dtype=np.float64)
    out = np.zeros_like(z)
    if contacts.count == 0:
        return out
    i = np.searchsorted(contacts.z_m, z, side="right") - 1
    ok = i >= 0
    ii = np.where(ok, i, 0)
    x = (z - contacts.z_m[ii]) / contacts.width_m[ii]
    inside = ok & (x >= 0.0) & (x < 1.0)
    out[inside] = (contacts.mass_kg[ii[inside]] / contacts.width_m[ii[inside]]
                   * (0.5 * math.pi) * np.sin(math.pi * x[inside]))
    return out
