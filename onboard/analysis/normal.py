"""Normal equations of the linear soil model at any beta, from sums that do not depend on beta (pure).

With beta fixed, the soil's specific force is B(beta) x (onboard.physics.force.force_basis, per unit
probe mass) and the fit needs only the weighted sums B^T W B and B^T W y, together with the same sums
for dB/dz when the contact shift is free. Almost all of B is a fixed function of the data times a
coefficient of beta: by stage, the geometry is a polynomial in depth (stage 1), a polynomial in
u = Z - Lc (stage 2 volume and flux) or a constant (stages 3 and 4), and the aftbody area does not
depend on beta at all. So

    [B | dB/dz] = Psi M(beta) + E(beta)

where the 23 columns of Psi are functions of the data only (built once per data set), M is a 23 x 6
matrix of beta's coefficients, and E holds the one part that is not a polynomial, the frustum term of
the stage-2 strength area A4, on the few stage-2 rows. The sums then cost a few 23 x 23 products and
one pass over the stage-2 rows per beta (onboard.analysis.kernels, compiled C) instead of a pass
over every fit point. Units: SI; the basis is per unit probe mass (m/s^2 per unit parameter).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.kernel_steps import (
    CoarseLayouts,
    TrialStep,
    beta_step,
    coarse_fit,
    coarse_runs,
    run_sums,
)
from onboard.analysis.kernels import (
    Arrays,
    model_accel,
    normal_beta,
    normal_step,
    psi_columns,
    sums_arrays,
)
from onboard.physics.force import axial_factor
from onboard.physics.geometry import Constants
from onboard.physics.params import Probe

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: (row of Psi, column of [B | dB/dz]) of each entry that NormalSums.normal sets in M, in its order.
_M_CELLS = (
    (0, 0), (5, 0), (6, 0), (7, 0), (8, 0), (9, 0), (10, 0), (11, 0), (12, 0), (13, 0),
    (3, 3), (5, 3), (6, 3), (8, 3), (9, 3), (10, 3),
    (1, 1), (14, 1), (16, 1), (2, 2), (15, 2), (17, 2), (4, 4), (18, 4), (1, 5), (14, 5), (16, 5),
    (19, 5), (20, 1), (21, 2), (22, 4), (20, 5),
)  # fmt: skip
_M_CELL_ARRAY = np.array(_M_CELLS, dtype=np.int64)
_M_CELL_ARRAY.setflags(write=False)


class NormalSums:
    """The beta-independent part for depths ``z_m`` (increasing), speeds ``v_mps``, the added-mass
    acceleration ``dvdt_mps2``, weights ``w`` and the fitted specific force ``y_mps2``."""

    def __init__(self, z_m: FloatArray, v_mps: FloatArray, dvdt_mps2: FloatArray, w: FloatArray,
                 y_mps2: FloatArray, probe: Probe, gravity_mps2: float) -> None:
        self.probe = probe
        self._coef = Coefficients(probe, gravity_mps2)
        psi, self._i2, self._u2, self._z2, s2 = _psi(z_m, v_mps, dvdt_mps2, probe)
        self._psi = psi
        psi_w = psi * w[:, None]
        self._p = psi.T @ psi_w
        self._q = psi_w.T @ y_mps2
        self._sums = sums_arrays(self._p, self._q, _M_CELL_ARRAY, psi_w[s2], self._u2, self._z2,
                                 w[s2], w[s2] * y_mps2[s2])  # fmt: skip
        self._model_in: Arrays | None = None  # for model(), made on first use

    @classmethod
    def _of(cls, probe: Probe, coef: Coefficients, psi: FloatArray, i2: int, u2: FloatArray,
            z2: FloatArray, sums: Arrays) -> NormalSums:
        """Sums made elsewhere (RunSums): Psi's rows, the first stage-2 row, its rows' u and Z,
        and the kernels' inputs."""
        self = cls.__new__(cls)
        self.probe, self._coef, self._psi, self._i2, self._u2, self._z2 = probe, coef, psi, i2, u2, z2
        self._sums, self._model_in = sums, None
        return self

    def normal(self, k: Constants) -> tuple[FloatArray, FloatArray]:
        """B^T W B and B^T W y for [B | dB/dz] at the beta of ``k``: a 6 x 6 matrix and a 6-vector
        (the columns of B per unit rho_f, sigma_c and rho0 tan(phi), then their depth derivatives)."""
        return normal_step(self._sums, self._coef.at(k))

    def normal_at(self, beta: float) -> tuple[FloatArray, FloatArray, int]:
        """:meth:`normal` at ``beta``, and the address of the buffer holding B^T W B (0 where the
        kernels are not built): one compiled call where they are."""
        got = normal_beta(self._sums, self._coef.compiled_in, beta)
        if got is not None:
            return got
        g6, h6 = normal_step(self._sums, self._coef.at(Constants.of(self.probe, beta)))
        return g6, h6, 0

    def trial(self, beta: float, yy: float, rho_f: float, layout: Arrays, n0: int, tie_j: int,
              ratio: float, offset: float, with_cov: bool,
              hint: tuple[tuple[int, ...], bool] | None) -> TrialStep | None:
        """kernel_steps.beta_step on these sums: :meth:`normal_at` and the solve at ``beta`` in
        one compiled call, or None without the kernels."""
        return beta_step(self._sums, self._coef.compiled_in, beta, yy, rho_f, layout, n0, tie_j,
                         ratio, offset, with_cov, hint)

    def coarse(self, yy: float, grid: Arrays, layouts: CoarseLayouts, tan_max: float,
               offset: float) -> tuple[FloatArray, int] | None:
        """kernel_steps.coarse_fit on these sums (``yy`` = y.W.y): per law (beta, chi2, rho_f,
        sigma_c, X) and the normal equations made, or None (the Python path decides)."""
        return coarse_fit(self._sums, self._coef.compiled_in, yy, grid, layouts, tan_max, offset)

    def model(self, k: Constants, x: FloatArray) -> FloatArray:
        """B x at every fit point (m/s^2) for the soil parameters x = (rho_f, sigma_c, rho0 tan
        phi) at the beta of ``k``: what force_basis(...) @ x gives, from the same sums."""
        if self._model_in is None:
            self._model_in = Arrays(self._psi, self._u2, self._z2)
        return model_accel(self._model_in, self._i2, _M_CELL_ARRAY, self._coef.at(k),
                           np.ascontiguousarray(x, dtype=np.float64))  # fmt: skip


class RunSums:
    """The normal sums of any run of consecutive rows of one data set (the layer above or below a
    trial interface): Psi once for all rows, then one product over the run's rows, which are
    views (no copy, no Psi per run). Arguments as NormalSums'."""

    def __init__(self, z_m: FloatArray, v_mps: FloatArray, dvdt_mps2: FloatArray, w: FloatArray,
                 y_mps2: FloatArray, probe: Probe, gravity_mps2: float) -> None:
        self.probe, self.n = probe, z_m.size
        self._coef = Coefficients(probe, gravity_mps2)
        psi, self._i2, self._u2, self._z2, s2 = _psi(z_m, v_mps, dvdt_mps2, probe)
        self._psi, self._s2 = psi, s2
        self._psi_w = psi * w[:, None]
        self._w, self._y, self._wy = w, y_mps2, w * y_mps2
        # the stage-2 part of a run's kernel inputs, by its rows: most runs share one of a few
        self._stage2: dict[tuple[int, int], tuple[Arrays, FloatArray, FloatArray]] = {}
        self._runs: tuple[Arrays, Arrays] | None = None  # coarse_runs' tables, made at its first call

    def run(self, start: int, stop: int) -> tuple[NormalSums, float]:
        """The NormalSums of rows start..stop-1 and their y.W.y."""
        if not 0 <= start < stop <= self.n:
            raise ValueError(f"rows {start}..{stop} are not a run of {self.n} rows")
        s = slice(start, stop)
        psi, psi_w = self._psi[s], self._psi_w[s]
        # the run's stage-2 rows: where the two ranges overlap
        a2 = max(self._s2.start, start)
        key = (a2, max(a2, min(self._s2.stop, stop)))
        if key not in self._stage2:
            s2 = slice(*key)
            i0, k = a2 - self._s2.start, s2.stop - s2.start
            u2, z2 = self._u2[i0:i0 + k], self._z2[i0:i0 + k]
            self._stage2[key] = (Arrays(_M_CELL_ARRAY, self._psi_w[s2], u2, z2, self._w[s2],
                                        self._wy[s2]), u2, z2)  # fmt: skip
        stage2, u2, z2 = self._stage2[key]
        sums = Arrays.joined(Arrays(psi.T @ psi_w, psi_w.T @ self._y[s]), stage2)
        i2 = min(max(self._i2 - start, 0), stop - start)
        return NormalSums._of(self.probe, self._coef, psi, i2, u2, z2, sums), \
            float(self._wy[s] @ self._y[s])

    def coarse_runs(self, starts: IntArray, stops: IntArray, grid: Arrays, layouts: CoarseLayouts,
                    tan_max: float, offset: float, softest_pa: float
                    ) -> tuple[FloatArray, NDArray[np.int64]] | None:
        """kernel_steps.coarse_runs on these rows: each run's (head or tail) coarse fit and the
        law its layer takes, from running sums made at the first call (the many trial
        interfaces of one scan share them); None without the compiled kernels."""
        if self._runs is None:
            tables = run_sums(self._psi, self._psi_w, self._y, self._wy)
            if tables is None:
                return None
            s2 = self._s2
            self._runs = (Arrays(*tables), Arrays(_M_CELL_ARRAY, self._psi_w[s2], self._u2,
                                                  self._z2, self._w[s2], self._wy[s2]))
        tables_a, stage2 = self._runs
        return coarse_runs(self._coef.compiled_in, tables_a, stage2, (self._s2.start, self._s2.stop),
                           grid, layouts, tan_max, offset, softest_pa, starts, stops)


def model_at(z_m: FloatArray, v_mps: FloatArray, dvdt_mps2: FloatArray, probe: Probe,
             gravity_mps2: float, k: Constants, x: FloatArray) -> FloatArray:
    """B x (m/s^2) at depths ``z_m`` (increasing), speeds ``v_mps`` and added-mass accelerations
    ``dvdt_mps2`` for x at the beta of ``k``, as :meth:`NormalSums.model` gives it, without the
    normal sums (a model evaluation only: Psi and one pass, no products)."""
    psi, i2, u2, z2, _ = _psi(z_m, v_mps, dvdt_mps2, probe)
    return model_accel(Arrays(psi, u2, z2), i2, _M_CELL_ARRAY, Coefficients(probe, gravity_mps2).at(k),
                       np.ascontiguousarray(x, dtype=np.float64))  # fmt: skip


def _psi(z_m: FloatArray, v_mps: FloatArray, dvdt_mps2: FloatArray, probe: Probe
         ) -> tuple[FloatArray, int, FloatArray, FloatArray, slice]:
    """Psi at the data, the first stage-2 row, the stage-2 rows' u = Z - Lc and Z, their slice."""
    th = probe.theta_rad
    lc = probe.cone_length_m
    z23 = lc / math.cos(th) ** 2
    i1, i2, i3 = (int(i) for i in np.searchsorted(z_m, (0.0, lc, z23), side="right"))
    z = np.ascontiguousarray(z_m, dtype=np.float64)
    psi = psi_columns(z, np.ascontiguousarray(v_mps, dtype=np.float64),
                      np.ascontiguousarray(dvdt_mps2, dtype=np.float64), lc,
                      probe.aftbody_length_m, 2.0 * math.pi * probe.radius_m, (i1, i2, i3))  # fmt: skip
    s2 = slice(i2, i3)
    return psi, i2, np.ascontiguousarray(z[s2] - lc), np.ascontiguousarray(z[s2]), s2


class Coefficients:
    """The values of M at _M_CELLS, then the 8 constants of A4's frustum term, at any beta, for one
    probe and gravity."""

    def __init__(self, probe: Probe, gravity_mps2: float) -> None:
        self.probe = probe
        self._kk = axial_factor(probe)
        self._s = math.sin(probe.theta_rad)
        self._kg = probe.k0 * gravity_mps2
        #: the probe as the compiled coefficients (kernels.normal_beta) take it
        self.compiled_in = Arrays(np.array([probe.theta_rad, probe.radius_m, probe.mass_kg,
                                            probe.friction_coefficient, self._kg]))

    def at(self, k: Constants) -> FloatArray:
        """M's values and the frustum constants at the beta of ``k``."""
        mp = self.probe.mass_kg
        mu = self.probe.friction_coefficient / mp
        k0 = self._kk * self._s / mp  # inertia: K sin(theta) (F v^2 + V dv/dt)
        k1 = self._kk / mp  # strength area: K A
        kg = self._kg
        c3, c2, c1, c0 = k.v2c
        f2, f1, f0 = k.f2c
        s1, s3 = k1 * k.a1c, k1 * k.a3
        ar, a3z = k.s * k.c / k.q, 1.0 - k.s * k.s / k.q
        s2c = k1 * math.pi * ar * math.hypot(ar, a3z)  # K a1: A4's cone term per Z^2
        return np.array((
            # B0 (rho_f): K sin(theta) (F v^2 + V dv/dt), stage by stage; then its slope
            k0 * k.b1, k0 * f0, k0 * f1, k0 * f2, k0 * c0, k0 * c1, k0 * c2, k0 * c3, k0 * k.f3,
            k0 * k.v3,
            k0 * k.b1, k0 * f1, 2.0 * k0 * f2, k0 * c1, 2.0 * k0 * c2, 3.0 * k0 * c3,
            # B1 (sigma_c): K A + mu A_aft; B2 (rho0 tan phi) = K0 g Z B1; their slopes
            s1, s3, mu, kg * s1, kg * s3, kg * mu, 2.0 * s1, mu, 3.0 * kg * s1, kg * s3, kg * mu, kg * mu,
            # stage 2's cone term: a1 Z^2 in B1, g K0 a1 Z^3 in B2, their slopes 2 a1 Z, 3 g K0 a1 Z^2
            s2c, kg * s2c, 2.0 * s2c, 3.0 * kg * s2c,
            # A4's frustum term: r_beta1 - r_beta, Z1 - Z3 and r_beta1 + r_beta, each linear in u
            k.rp - ar * k.lc, k.k - ar, k.lc * (1.0 - a3z), (1.0 - 1.0 / k.q) - a3z,
            k.rp + ar * k.lc, k.k + ar, math.pi * k1, math.pi * k1 * kg,
        ))  # fmt: skip
