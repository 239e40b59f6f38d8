"""The compiled paths that stand for several steps against the steps themselves: the coarse fit
(kernel_steps.coarse_fit) against the Python grid search, the exact solve (kernel_steps.exact_step) against
the linear step and face solver called in turn, a trial beta in one call (kernel_steps.beta_step)
against the normal equations and the solve called in turn, and the normal sums of a run of rows
(normal.RunSums) against those made from the run's own data."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.analysis import kernels
from onboard.analysis.beta_problem import BetaProblem, StrengthLaw
from onboard.analysis.fitdata import FitData
from onboard.analysis.inversion import COARSE_GRID, _coarse_python, coarse_best
from onboard.analysis.normal import NormalSums, RunSums
from onboard.physics import Probe
from onboard.physics.geometry import Constants

LAWS = (StrengthLaw.FRICTIONAL, StrengthLaw.COHESIVE)


def _data(rng: np.random.Generator, probe: Probe, law: StrengthLaw, noise: float) -> FitData:
    """A penetration's fit points from the linear model itself at a drawn soil, plus noise."""
    n = int(rng.integers(40, 400))
    depth = probe.cone_length_m + probe.aftbody_length_m * 0.8 + float(rng.uniform(0.05, 0.4))
    z = np.linspace(0.0005, depth, n)
    v = float(rng.uniform(3.4, 20.0)) * np.sqrt(np.clip(1.0 - z / (1.05 * depth), 0.0, None)) + 0.2
    t = np.concatenate(([0.0], np.cumsum(np.diff(z) / v[1:])))
    beta = float(np.exp(rng.uniform(np.log(0.01), np.log(0.3))))
    rho_f = float(rng.uniform(1400, 2100))
    x = np.array([rho_f, float(rng.uniform(1e4, 2e5)), 0.0]) if law is StrengthLaw.COHESIVE else \
        np.array([rho_f, 0.0, rho_f * (1 - beta) * np.tan(np.radians(rng.uniform(30, 45)))])
    w = rng.integers(1, 4, n).astype(float)
    a_smooth = np.full(n, 200.0)
    sums = NormalSums(z, v, 9.81 - a_smooth, w, np.zeros(n), probe, 9.81)
    clean = sums.model(Constants.of(probe, beta), x)
    y = clean + rng.normal(0.0, noise * float(np.max(np.abs(clean))), n) / np.sqrt(w)
    return FitData(t, z, v, y, w, clean)


def test_the_compiled_coarse_fit_equals_the_python_steps() -> None:
    """Both laws on sands and clays, some fits held on a bound (a clay's phi at 0, a sand's sigma_c
    at 0), in air and under water: the same beta, chi2, soil and count of normal equations as the
    grid search and parabola step in Python, to the last bit."""
    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    rng = np.random.default_rng(31)
    on_bound = 0
    for trial in range(120):
        probe = Probe(float(rng.uniform(2, 20)), float(rng.uniform(0.03, 0.08)),
                      float(rng.uniform(20, 45)), float(rng.uniform(0.2, 0.6)),
                      float(rng.uniform(0.2, 0.45)), float(rng.uniform(0.3, 0.75)))
        law = LAWS[trial % 2]
        d = _data(rng, probe, law, float(rng.choice([0.002, 0.02, 0.2])))
        rho_w = 1025.0 if trial % 5 == 0 else 0.0
        compiled = BetaProblem(d, probe, 9.81, None, rho_w)
        got = compiled.coarse(LAWS, COARSE_GRID)
        assert got is not None
        plain = BetaProblem(d, probe, 9.81, None, rho_w)
        want = _coarse_python(plain, LAWS)
        assert compiled.n_evals == plain.n_evals
        for lw in LAWS:
            assert got[lw].beta == want[lw].beta
            assert got[lw].chi2 == want[lw].chi2
            np.testing.assert_array_equal(got[lw].x, want[lw].x)
            on_bound += int(got[lw].x[1] == 0.0 or got[lw].x[2] == 0.0)
    assert on_bound >= 20  # the bounded solves were exercised, not only interior optima


def test_the_coarse_fit_leaves_what_it_cannot_solve_to_python() -> None:
    """A singular system (every point at one depth): the kernel declines, the caller's Python
    steps decide, and the fit of rho0 given is never the kernel's."""
    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    probe = Probe(8.0, 0.05, 30.0, 0.4, 0.3, 0.5)
    n = 30
    z = np.full(n, 0.2)
    d = FitData(np.arange(n) * 1e-4, z, np.full(n, 3.0), np.full(n, 100.0), np.ones(n),
                np.full(n, 100.0))
    assert BetaProblem(d, probe, 9.81, None).coarse(LAWS, COARSE_GRID) is None
    fits = coarse_best(BetaProblem(d, probe, 9.81, None), LAWS)  # the Python steps decide
    assert set(fits) == set(LAWS) and all(np.isfinite(f.chi2) for f in fits.values())
    good = _data(np.random.default_rng(2), probe, StrengthLaw.FRICTIONAL, 0.01)
    assert BetaProblem(good, probe, 9.81, 1600.0).coarse(LAWS, COARSE_GRID) is None


def test_the_exact_step_equals_the_linear_step_then_the_face_solver(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """BetaProblem.solve (exact, no covariance) with the one-call path and without it, over both
    laws and the general one, rho0 free and given, the contact shift free and not, across beta: the
    same fits to the last bit and the same faces remembered; many of them on a bound or the tie."""
    from onboard.analysis import beta_problem

    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    rng = np.random.default_rng(12)
    laws = (*LAWS, StrengthLaw.COHESIVE_FRICTIONAL)
    cases = []
    for trial in range(30):
        probe = Probe(float(rng.uniform(2, 20)), float(rng.uniform(0.03, 0.08)),
                      float(rng.uniform(20, 45)), float(rng.uniform(0.2, 0.6)),
                      float(rng.uniform(0.2, 0.45)), float(rng.uniform(0.3, 0.75)))
        d = _data(rng, probe, LAWS[trial % 2], float(rng.choice([0.005, 0.05])))
        cases.append((probe, d, None if trial % 3 else float(rng.uniform(1300, 1900))))

    def run() -> tuple[list[tuple[float, float, np.ndarray, float]], list[object]]:
        fits, faces = [], []
        for probe, d, rho0 in cases:
            prob = BetaProblem(d, probe, 9.81, rho0)
            for beta in np.geomspace(0.004, 0.5, 9):
                for shift in (False, True):
                    nrm = prob.normal(float(beta), shift)
                    for law in laws:
                        f = prob.solve(float(beta), law, nrm)
                        fits.append((f.beta, f.chi2, f.x, f.shift_m))
            faces.append(dict(prob._faces))
        return fits, faces

    fast, fast_faces = run()
    monkeypatch.setattr(beta_problem, "exact_step", lambda *a: None)
    plain, plain_faces = run()
    assert fast_faces == plain_faces
    for (bf, cf, xf, sf), (bp, cp, xp, sp) in zip(fast, plain, strict=True):
        assert (bf, cf, sf) == (bp, cp, sp)
        np.testing.assert_array_equal(xf, xp)
    held = sum(bool(f) for fc in fast_faces for f in fc.values())  # type: ignore[attr-defined]
    assert held >= 30


def test_a_trial_beta_in_one_call_equals_the_normal_equations_then_the_solve() -> None:
    """BetaProblem.fit_at (kernel_steps.beta_step: the normal equations and the solve in one
    call) against solve(normal(...)) on a twin problem, over the three laws, rho0 free and given,
    the shift free and not, with the covariance and without, across beta: the same fits, the
    same covariances and the same faces remembered, to the last bit."""
    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    rng = np.random.default_rng(19)
    laws = (*LAWS, StrengthLaw.COHESIVE_FRICTIONAL)
    compared = 0
    for trial in range(24):
        probe = Probe(float(rng.uniform(2, 20)), float(rng.uniform(0.03, 0.08)),
                      float(rng.uniform(20, 45)), float(rng.uniform(0.2, 0.6)),
                      float(rng.uniform(0.2, 0.45)), float(rng.uniform(0.3, 0.75)))
        d = _data(rng, probe, LAWS[trial % 2], float(rng.choice([0.005, 0.05])))
        rho0 = None if trial % 3 else float(rng.uniform(1300, 1900))
        one, two = BetaProblem(d, probe, 9.81, rho0), BetaProblem(d, probe, 9.81, rho0)
        for beta in np.geomspace(0.004, 0.5, 9):
            for shift in (False, True):
                for law in laws:
                    for cov in (False, True):
                        got = one.fit_at(float(beta), law, shift, with_cov=cov)
                        want = two.solve(float(beta), law, two.normal(float(beta), shift),
                                         with_cov=cov)
                        assert (got.beta, got.chi2, got.shift_m) == (want.beta, want.chi2,
                                                                     want.shift_m)
                        np.testing.assert_array_equal(got.x, want.x)
                        np.testing.assert_array_equal(got.cov_unit, want.cov_unit)
                        compared += 1
        assert one._faces == two._faces and one.n_evals == two.n_evals
    assert compared == 24 * 9 * 2 * 3 * 2


def test_a_run_of_rows_has_the_normal_sums_of_its_own_data() -> None:
    """Heads, tails and middles, inside stage 2 and beyond it: the normal equations, y.W.y and
    the model of RunSums.run equal NormalSums of the same rows; a run that is not one is refused."""
    probe = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)
    rng = np.random.default_rng(5)
    n = 300
    z = np.sort(rng.uniform(0.0, probe.cone_length_m / np.cos(probe.theta_rad) ** 2 + 0.3, n))
    v, dvdt = rng.uniform(0.5, 12.0, n), rng.normal(0.0, 300.0, n)
    w, y = rng.integers(1, 4, n).astype(float), rng.normal(0.0, 200.0, n)
    runs = RunSums(z, v, dvdt, w, y, probe, 9.81)
    x = np.array([1700.0, 2.0e4, 800.0])
    stage2 = int(np.searchsorted(z, probe.cone_length_m))
    for a, b in ((0, 40), (0, stage2 + 3), (stage2 + 2, n), (stage2 - 5, stage2 + 5), (250, n),
                 (0, n)):
        s = slice(a, b)
        own = NormalSums(z[s], v[s], dvdt[s], w[s], y[s], probe, 9.81)
        got, yy = runs.run(a, b)
        assert yy == pytest.approx(float(y[s] @ (w[s] * y[s])), rel=1e-13)
        for beta in (0.004, 0.05, 0.4):
            k = Constants.of(probe, beta)
            for gv, ov in zip(got.normal(k), own.normal(k), strict=True):
                np.testing.assert_allclose(gv, ov, rtol=1e-12, atol=1e-12 * float(np.abs(ov).max()))
            np.testing.assert_allclose(got.model(k, x), own.model(k, x), rtol=1e-13)
    for a, b in ((5, 5), (-1, 10), (0, n + 1)):
        with pytest.raises(ValueError, match="not a run"):
            runs.run(a, b)


def test_the_layers_coarse_fits_in_one_call_equal_each_layers_own() -> None:
    """beta_problem.coarse_layers (the two-layer scan's layers, every head and tail of the rows in
    one compiled call, from running sums) against each layer's own coarse fit and law
    (layers._best_law on the layer's data): the same law and chi2 to 1e-9 (the running sums add
    in another order than the product over the layer's rows), and almost always the same beta."""
    from onboard.analysis import layers
    from onboard.analysis.beta_problem import coarse_layers
    from onboard.analysis.classify import softest_clay_pa
    from onboard.physics.medium import AIR

    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    rng = np.random.default_rng(44)
    compared = same_beta = 0
    for trial in range(12):
        probe = Probe(float(rng.uniform(2, 20)), float(rng.uniform(0.03, 0.08)),
                      float(rng.uniform(20, 45)), float(rng.uniform(0.2, 0.6)),
                      float(rng.uniform(0.2, 0.45)), float(rng.uniform(0.3, 0.75)))
        d = _data(rng, probe, LAWS[trial % 2], 0.02)
        n = d.t_s.size
        runs = RunSums(d.depth_m, d.v_mps, 9.81 - d.a_smooth_mps2, d.weight, d.accel_mps2, probe,
                       9.81)
        cuts = rng.integers(16, n - 16, 5)
        starts = np.array([0] * 5 + list(cuts), dtype=np.int64)
        stops = np.array(list(cuts) + [n] * 5, dtype=np.int64)
        got = coarse_layers(runs, starts, stops, COARSE_GRID, 0.0, softest_clay_pa(AIR))
        assert got is not None
        rows, ok = got
        for r, (a, b) in enumerate(zip(starts, stops, strict=True)):
            keep = np.zeros(n, dtype=bool)
            keep[a:b] = True
            own = layers._best_law(layers._subset(d, keep), probe, 9.81, AIR)
            assert ok[r] == 1 and own is not None
            side = layers._side_of(got, r)
            assert side is not None and side.law is own.law
            assert side.chi2 == pytest.approx(own.chi2, rel=1e-9)
            same_beta += side.fit.beta == pytest.approx(own.fit.beta, rel=1e-9)
            compared += 1
    assert compared == 120
    # where the profile is flat to the last digits (a fit held on its bounds, beta no longer
    # felt) the grid's best point and the parabola's tie, and rounding picks either: measured
    # 117 of 120 the same beta, the other 3 at a chi2 equal to 1e-12
    assert same_beta >= 114
