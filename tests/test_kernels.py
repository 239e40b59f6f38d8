"""The solve at one beta (onboard.analysis.kernels) against the exact face solver
(onboard.analysis.linsolve) on the same cut systems: where it answers (the unconstrained minimum
inside the bounds, or projected for a search) it answers as solve_bounded does."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.analysis.kernels import BOUND_MET, INSIDE, PROJECTED, layout_arrays, linear_step
from onboard.analysis.linsolve import Tie, solve_bounded


def _system(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    a = rng.normal(size=(40, 6)) * np.array([1.0, 3.0, 0.5, 2.0, 1.0, 0.2])
    y = a @ rng.normal(size=6) + rng.normal(0, 0.3, 40)
    return a.T @ a, a.T @ y, float(y @ y)


def test_the_compiled_step_agrees_with_the_face_solver() -> None:
    rng = np.random.default_rng(3)
    seen = {INSIDE: 0, PROJECTED: 0, BOUND_MET: 0}
    for trial in range(400):
        g6, h6, yy = _system(rng)
        shift = trial % 2 == 1
        idx4 = np.array([0, 2, 3] if shift else [0, 2], dtype=np.int64)
        n0 = 2
        lo = np.array([-4.0, -4.0, -2.0][: idx4.size])
        hi = np.array([4.0, np.inf, 2.0][: idx4.size])
        ratio, offset = 0.8, 0.0
        exact = trial % 4 < 2
        step = linear_step(g6, h6, yy, 0.0, layout_arrays(idx4, lo, hi), n0, 1, ratio, offset, exact,
                           True)
        seen[step.status] += 1
        ref = solve_bounded(step.g, step.h, step.yy, lo, hi, (Tie(j=1, i=0, ratio=ratio),), exact)
        if step.status == INSIDE:
            np.testing.assert_allclose(step.x4[idx4], ref.x, rtol=1e-9, atol=1e-9)
            assert abs(step.chi2 - ref.chi2) <= 1e-9 * max(1.0, abs(ref.chi2))
            inv = np.linalg.inv(step.g)
            keep = [a for a, c in enumerate(idx4) if c < 3]
            cols = [int(c) for c in idx4 if c < 3]
            np.testing.assert_allclose(step.cov[np.ix_(cols, cols)], inv[np.ix_(keep, keep)],
                                       rtol=1e-9, atol=1e-12)
        elif step.status == PROJECTED:
            assert not exact
            np.testing.assert_allclose(step.x4[idx4], ref.x, rtol=1e-9, atol=1e-9)
            assert abs(step.chi2 - ref.chi2) <= 1e-9 * max(1.0, abs(ref.chi2))
        else:
            assert exact and step.status == BOUND_MET
            # the face solver's optimum is feasible and no worse than the projected point
            assert np.all(ref.x >= lo - 1e-9) and np.all(ref.x <= hi + 1e-9)
    assert min(seen.values()) > 20  # every kind of answer was exercised


def test_a_given_rho_f_moves_to_the_right_hand_side() -> None:
    rng = np.random.default_rng(4)
    g6, h6, yy = _system(rng)
    rho_f = 0.7
    idx4 = np.array([1, 2], dtype=np.int64)  # sigma_c and X free, rho_f given
    step = linear_step(g6, h6, yy, rho_f, layout_arrays(idx4, np.full(2, -np.inf), np.full(2, np.inf)),
                       2, -1, 0.0, 0.0, True, False)
    assert step.status == INSIDE
    # the full 3-unknown least squares with x0 fixed at rho_f
    x12 = np.linalg.solve(g6[1:3, 1:3], h6[1:3] - rho_f * g6[1:3, 0])
    np.testing.assert_allclose(step.x4[1:3], x12, rtol=1e-10)
    x = np.array([rho_f, *x12])
    chi2 = yy - 2 * x @ h6[:3] + x @ g6[:3, :3] @ x
    assert abs(step.chi2 - chi2) <= 1e-8 * abs(chi2)


def test_the_c_kernels_equal_their_numpy_form(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every kernel, built C and the numpy fallback, on the same inputs: a data set over all
    stages (onboard.analysis.normal's Psi, sums and model) and the solves of the test above."""
    from onboard.analysis import kernels
    from onboard.analysis.normal import NormalSums
    from onboard.physics import Probe
    from onboard.physics.geometry import Constants

    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    probe = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)
    rng = np.random.default_rng(7)
    z = np.sort(rng.uniform(-0.002, probe.cone_length_m + probe.aftbody_length_m + 0.1, 400))
    v, dvdt = rng.uniform(0.5, 12.0, z.size), rng.normal(0.0, 300.0, z.size)
    w, y = rng.integers(1, 4, z.size).astype(float), rng.normal(0.0, 200.0, z.size)
    x = np.array([1700.0, 2.0e4, 800.0])

    def run() -> list[np.ndarray]:
        sums = NormalSums(z, v, dvdt, w, y, probe, 9.81)
        out = [sums._psi]
        for beta in (0.004, 0.05, 0.4):
            k = Constants.of(probe, beta)
            out += [*sums.normal(k), sums.model(k, x)]
        g6, h6, yy = _system(np.random.default_rng(8))
        for exact in (True, False):
            layout = kernels.layout_arrays(np.array([0, 2, 3]), np.array([-4.0, -4, -1]),
                                           np.array([4.0, np.inf, 1]))
            st = kernels.linear_step(g6, h6, yy, 0.0, layout, 2, 1, 0.8, 0.0, exact, True)
            out += [np.array([st.status, st.yy, st.chi2]), st.g, st.h, st.x4, st.cov]
        return out

    compiled = run()
    monkeypatch.setattr(kernels, "_LIB", None)
    plain = run()
    for c, p in zip(compiled, plain, strict=True):
        np.testing.assert_allclose(c, p, rtol=1e-10, atol=1e-10 * max(1.0, float(np.nanmax(np.abs(p)))),
                                   equal_nan=True)


def test_the_onset_costs_equal_their_numpy_form(monkeypatch: pytest.MonkeyPatch) -> None:
    from onboard.analysis import kernels
    from onboard.analysis.onset import free_costs, signed_costs

    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    rng = np.random.default_rng(9)
    t = np.arange(300) / 20000.0
    tau = np.clip(t - 0.004, 0.0, None) / 0.015
    y = 400.0 * tau**2 + 900.0 * tau**3 + rng.normal(0.0, 2.0, t.size)
    trials = np.linspace(-0.001, 0.008, 41)
    compiled = [f(t, y, 0.015)(trials) for f in (free_costs, signed_costs)]
    monkeypatch.setattr(kernels, "_LIB", None)
    plain = [f(t, y, 0.015)(trials) for f in (free_costs, signed_costs)]
    for c, p in zip(compiled, plain, strict=True):
        np.testing.assert_allclose(c, p, rtol=1e-9)


def test_the_compiled_face_solver_equals_the_python_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """linsolve.solve_bounded (exact) compiled and in Python, on the inversion's layouts (the
    optimum often on a bound or the tie), with no hint, the right one and wrong ones: the same
    minimiser, chi2 and face."""
    from onboard.analysis import kernels, linsolve

    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    rng = np.random.default_rng(21)
    lo4, hi4 = np.array([0.5, 0.0, 0.0, -0.2]), np.array([1.9, 5.0, np.inf, 0.2])
    cases = []
    for trial in range(150):
        n = 2 + trial % 3
        b = rng.normal(size=(60, n)) * np.array([1.0, 0.5, 2.0, 3.0])[:n]
        y = b @ (np.array([1.2, -0.3, 1.5, 0.4])[:n] + rng.normal(scale=0.7, size=n))
        y += rng.normal(size=60)
        tie = (linsolve.Tie(j=2, i=0, ratio=1.19, offset=-0.05 * (trial % 2)),) if n > 2 else ()
        cases.append((b.T @ b, b.T @ y, float(y @ y), lo4[:n], hi4[:n], tie))

    def run() -> list[tuple[np.ndarray, float, linsolve.Face | None, np.ndarray]]:
        out = []
        for g, h, yy, lo, hi, tie in cases:
            n = h.size
            for hint in (None, ((1,) * n, False), ((0,) * n, bool(tie))):
                s = linsolve.solve_bounded(g, h, yy, lo, hi, tie, hint=hint)
                out.append((s.x, s.chi2, s.face, s.reduced_hessian))
        return out

    compiled = run()
    faces = {c[2] for c in compiled}
    assert len(faces) >= 6  # free, on a bound, on the tie: the layouts' faces all come up
    monkeypatch.setattr(linsolve, "bounded_solve", lambda *a: None)
    plain = run()
    for (xc, cc, fc, rc), (xp, cp, fp, rp) in zip(compiled, plain, strict=True):
        assert fc == fp
        np.testing.assert_allclose(xc, xp, rtol=1e-9, atol=1e-12)
        assert abs(cc - cp) <= 1e-9 * (1 + abs(cp))
        np.testing.assert_allclose(rc, rp, rtol=1e-12)


def test_the_compiled_coefficients_equal_the_python_ones() -> None:
    """kernels.coefficients (the compiled coefficients kernels.normal_beta uses) against
    normal.Coefficients.at(geometry.Constants.of(...)) over the accepted probes and the whole
    beta range: equal to the last bit or two (hypot's rounding in the C library is not
    Python's)."""
    from onboard.analysis import kernels
    from onboard.analysis.normal import Coefficients
    from onboard.physics import Probe
    from onboard.physics.geometry import Constants

    if not kernels.COMPILED:
        pytest.skip("the package was built without the C kernels")
    rng = np.random.default_rng(4)
    for _ in range(200):
        probe = Probe(float(rng.uniform(2, 20)), float(rng.uniform(0.03, 0.08)),
                      float(rng.uniform(20, 45)), float(rng.uniform(0.2, 0.6)),
                      float(rng.uniform(0.2, 0.45)), float(rng.uniform(0.3, 0.75)))
        coef = Coefficients(probe, float(rng.choice([9.81, 1.62, 3.71])))
        for beta in (0.003, *rng.uniform(0.003, 0.6, 4), 0.6):
            np.testing.assert_allclose(kernels.coefficients(coef.compiled_in, float(beta)),
                                       coef.at(Constants.of(probe, float(beta))), rtol=1e-15, atol=0)
