"""The beta-independent normal sums against the explicit basis (force_basis) and its depth slope."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.analysis.normal import NormalSums
from onboard.physics import Probe
from onboard.physics.force import force_basis
from onboard.physics.geometry import Constants

PROBES = (Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5), Probe(2.0, 0.03, 20.0, 0.1, 0.0, 1.0),
          Probe(20.0, 0.08, 45.0, 0.6, 0.5, 0.4))  # fmt: skip


def _data(probe: Probe, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    # every stage: before contact, cone, stage 2, aftbody, past the aftbody
    z = np.sort(np.concatenate([rng.uniform(-0.002, 0.0, 3),
                                rng.uniform(0.0, 1.5 * probe.cone_length_m, 80),
                                rng.uniform(0.0, probe.cone_length_m + probe.aftbody_length_m + 0.2, 60)]))
    v = rng.uniform(0.5, 15.0, z.size)
    dvdt = rng.normal(0.0, 300.0, z.size)
    w = rng.integers(1, 5, z.size).astype(float)
    y = rng.normal(0.0, 100.0, z.size)
    return z, v, dvdt, w, y


@pytest.mark.parametrize("probe", PROBES)
@pytest.mark.parametrize("beta", [0.004, 0.03, 0.2, 0.55])
def test_sums_equal_the_explicit_basis_and_its_slope(probe: Probe, beta: float) -> None:
    z, v, dvdt, w, y = _data(probe, 1)
    g = 3.71
    sums = NormalSums(z, v, dvdt, w, y, probe, g)
    g6, h6 = sums.normal(Constants.of(probe, beta))

    def basis(zz: np.ndarray) -> np.ndarray:
        b: np.ndarray = force_basis(zz, v, dvdt, probe, beta, g) / probe.mass_kg
        return b

    b = basis(z)
    dz = 1e-7  # the slope at fixed v and dv/dt, by central differences away from stage edges
    bz = (basis(z + dz) - basis(z - dz)) / (2 * dz)
    full = np.hstack([b, bz])
    ref_g, ref_h = full.T @ (full * w[:, None]), full.T @ (w * y)
    scale = np.sqrt(np.outer(np.diag(ref_g), np.diag(ref_g)))
    # B itself is exact; the slope's finite differences are good to ~1e-7 of its size
    np.testing.assert_allclose(g6[:3, :3], ref_g[:3, :3], rtol=1e-10, atol=1e-12 * scale[:3, :3].max())
    np.testing.assert_allclose(h6[:3], ref_h[:3], rtol=1e-10, atol=1e-9 * np.abs(ref_h[:3]).max())
    assert np.all(np.abs(g6 - ref_g) <= 1e-6 * scale + 1e-300)
    assert np.all(np.abs(h6 - ref_h) <= 1e-6 * np.sqrt(np.diag(ref_g) * float(y @ (w * y))))


@pytest.mark.parametrize("probe", PROBES)
@pytest.mark.parametrize("beta", [0.004, 0.03, 0.2, 0.55])
def test_model_equals_the_explicit_basis_times_x(probe: Probe, beta: float) -> None:
    z, v, dvdt, w, y = _data(probe, 2)
    g = 9.81
    sums = NormalSums(z, v, dvdt, w, y, probe, g)
    x = np.array([1700.0, 3.0e4, 900.0])
    ref = force_basis(z, v, dvdt, probe, beta, g) / probe.mass_kg @ x
    got = sums.model(Constants.of(probe, beta), x)
    np.testing.assert_allclose(got, ref, rtol=1e-11, atol=1e-12 * float(np.abs(ref).max()))
