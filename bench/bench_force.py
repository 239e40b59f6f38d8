"""Cost of the vectorised resisting force against a per-sample Python loop, in the same run.

    .venv/bin/python bench/bench_force.py
"""

from __future__ import annotations

import math
import time

import numpy as np

from onboard.physics import Probe, Soil, geometry, resisting_force_n
from onboard.physics.force import axial_factor, force_basis
from onboard.physics.geometry import Constants, geometry_at


def best_of(fn, repeat: int = 7, number: int = 50) -> float:  # type: ignore[no-untyped-def]
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def main() -> None:
    probe = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)
    soil = Soil(1730.0, 0.016, 0.0, 45.0)
    rng = np.random.default_rng(0)
    n = 1000
    z = np.sort(rng.uniform(0, 0.29, n))
    v = np.linspace(15.2, 0, n)
    a = rng.uniform(-1400, 0, n)
    k = Constants.of(probe, soil.beta)
    kk, s = axial_factor(probe), math.sin(probe.theta_rad)

    def loop() -> list[float]:
        out = []
        for zi, vi, ai in zip(z.tolist(), v.tolist(), a.tolist(), strict=True):
            vol, flux, area, aft = geometry_at(zi, k)
            sig = soil.sigma_c_pa + probe.k0 * soil.rho0_kgm3 * 9.81 * zi * soil.tan_phi
            out.append(kk * (soil.rho_f_kgm3 * s * (flux * vi * vi + vol * ai) + sig * area)
                       + probe.friction_coefficient * sig * aft)
        return out

    np.testing.assert_allclose(loop(), resisting_force_n(z, v, a, probe, soil, 9.81), rtol=1e-10)
    t_vec = best_of(lambda: resisting_force_n(z, v, a, probe, soil, 9.81))
    t_loop = best_of(loop, number=5)
    # The inversion's pattern: constants once per beta, then geometry + the linear basis.
    t_basis = best_of(lambda: force_basis(z, v, a, probe, soil.beta, 9.81,
                                          geom=geometry(z, probe, soil.beta, k)))
    print(f"resisting force, {n} samples: per-sample Python loop {t_loop * 1e6:.1f} us (baseline)")
    print(f"  vectorised, from scratch:          {t_vec * 1e6:.1f} us  x{t_loop / t_vec:.0f}")
    print(f"  vectorised, constants per beta:    {t_basis * 1e6:.1f} us  x{t_loop / t_basis:.0f}")


if __name__ == "__main__":
    main()
