"""The small constrained least-squares solver against scipy on random problems."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from onboard.analysis.linsolve import Tie, solve_bounded


def test_matches_a_general_solver_on_random_problems() -> None:
    rng = np.random.default_rng(3)
    for _ in range(60):
        b = rng.normal(size=(40, 3))
        y = rng.normal(size=40) * 3
        g, h, yy = b.T @ b, b.T @ y, float(y @ y)
        lo = np.array([0.0, 0.0, -np.inf])
        hi = np.array([1.0, np.inf, 2.0])
        ties = (Tie(j=1, i=0, ratio=0.8),)
        sol = solve_bounded(g, h, yy, lo, hi, ties)
        cons = [{"type": "ineq", "fun": lambda x: 0.8 * x[0] - x[1]}]
        def chi2(x: np.ndarray, g: np.ndarray = g, h: np.ndarray = h, yy: float = yy) -> float:
            return float(yy - 2 * x @ h + x @ g @ x)

        ref = minimize(chi2, np.zeros(3), method="SLSQP",
                       bounds=list(zip([0, 0, None], [1, None, 2], strict=True)), constraints=cons,
                       options={"ftol": 1e-12, "maxiter": 500})
        assert sol.chi2 <= ref.fun + 1e-6 * (1 + abs(ref.fun))
        assert np.all(sol.x >= lo - 1e-9) and np.all(sol.x <= hi + 1e-9)
        assert sol.x[1] <= 0.8 * sol.x[0] + 1e-9
        assert abs(sol.chi2 - float(np.sum((y - b @ sol.x) ** 2))) < 1e-6 * (1 + yy)


def test_inversion_layouts_against_a_general_solver() -> None:
    """The shapes the inversion solves: (rho_f, sigma_c, X, shift) with its bounds and the phi tie,
    and without the shift; the optimum often sits on a bound."""
    rng = np.random.default_rng(8)
    for trial in range(80):
        n = 3 + trial % 2
        b = rng.normal(size=(60, n)) * np.array([1.0, 0.5, 2.0, 3.0])[:n]
        x_true = np.array([1.2, -0.3, 1.5, 0.4])[:n] + rng.normal(scale=0.5, size=n)
        y = b @ x_true + rng.normal(size=60)
        g, h, yy = b.T @ b, b.T @ y, float(y @ y)
        lo = np.array([0.5, 0.0, 0.0, -0.2])[:n]
        hi = np.array([1.9, 5.0, np.inf, 0.2])[:n]
        ties = (Tie(j=2, i=0, ratio=1.19),)
        sol = solve_bounded(g, h, yy, lo, hi, ties)

        def chi2(x: np.ndarray, g: np.ndarray = g, h: np.ndarray = h, yy: float = yy) -> float:
            return float(yy - 2 * x @ h + x @ g @ x)

        ref = minimize(chi2, np.clip(np.zeros(n), lo, hi), method="SLSQP",
                       bounds=[(lo[k], hi[k] if np.isfinite(hi[k]) else None) for k in range(n)],
                       constraints=[{"type": "ineq", "fun": lambda x: 1.19 * x[0] - x[2]}],
                       options={"ftol": 1e-12, "maxiter": 500})  # fmt: skip
        assert sol.chi2 <= ref.fun + 1e-7 * (1 + abs(ref.fun))
        assert np.all(sol.x >= lo - 1e-9) and np.all(sol.x <= hi + 1e-9)
        assert sol.x[2] <= 1.19 * sol.x[0] + 1e-9
        assert abs(sol.chi2 - chi2(sol.x)) < 1e-9 * (1 + yy)
        # x = T phi + x0 over the unknowns left free, and the reduced Hessian is T^T G T
        m = len(sol.free)
        assert sol.transform.shape == (n, m) and sol.reduced_hessian.shape == (m, m)
        assert np.allclose(sol.reduced_hessian, sol.transform.T @ g @ sol.transform)


def test_a_hint_never_changes_the_answer() -> None:
    """The face of a previous solution is tried first; right or wrong, the optimum is the same."""
    rng = np.random.default_rng(12)
    lo = np.array([0.5, 0.0, 0.0, -0.2])
    hi = np.array([1.9, 5.0, np.inf, 0.2])
    ties = (Tie(j=2, i=0, ratio=1.19),)
    faces = [((1, 0, 0, 0), False), ((2, 1, 0, 2), False), ((0, 0, 0, 0), True), ((0, 2, 1, 0), False)]
    for _ in range(60):
        b = rng.normal(size=(60, 4)) * np.array([1.0, 0.5, 2.0, 3.0])
        y = b @ (np.array([1.2, -0.3, 1.5, 0.4]) + rng.normal(scale=0.6, size=4)) + rng.normal(size=60)
        g, h, yy = b.T @ b, b.T @ y, float(y @ y)
        ref = solve_bounded(g, h, yy, lo, hi, ties)
        for hint in ([ref.face] if ref.face is not None else []) + faces:
            got = solve_bounded(g, h, yy, lo, hi, ties, hint=hint)
            assert got.chi2 <= ref.chi2 + 1e-9 * (1 + abs(ref.chi2))
            np.testing.assert_allclose(got.x, ref.x, rtol=1e-7, atol=1e-9)
