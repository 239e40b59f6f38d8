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
