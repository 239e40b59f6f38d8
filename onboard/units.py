"""Unit constants used at the edges. Everything inside is SI."""

from __future__ import annotations

import math

#: Standard gravity, the unit of "g" in every decel_g figure (independent of the planet's gravity).
G0_MPS2 = 9.80665

#: Earth, Moon and Mars surface gravity (m/s^2), for presets and tests. Gravity is always a parameter.
GRAVITY_MPS2 = {"earth": 9.81, "moon": 1.62, "mars": 3.71}

#: Solid grain density of quartz-like soil minerals (kg/m^3), for the fractional density rho_f/rho_s.
RHO_SOLID_KGM3 = 2660.0
#: Fresh pore water (kg/m^3), what a clay's pores hold in air.
RHO_WATER_KGM3 = 1000.0


def deg2rad(deg: float) -> float:
    return deg * math.pi / 180.0
