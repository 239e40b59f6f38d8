"""The stacked onset costs against per-trial least squares (numpy lstsq, scipy nnls), and the contact
search on a synthetic onset whose contact is known."""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from onboard.analysis.onset import HOLDS_SD, fit_onset, free_costs, robust_onset, signed_costs

RNG = np.random.default_rng(4)
T = np.arange(0.0, 0.004, 5e-5)
T_C = 0.00123
TAU = np.clip(T - T_C, 0.0, None)
A = 4e7 * TAU**2 + 3e9 * TAU**3 + RNG.normal(0.0, 0.5, T.size)
TRIALS = np.linspace(0.0005, 0.0019, 15)
SCALE = float(T[-1])


def test_free_costs_equal_least_squares_per_trial() -> None:
    got = free_costs(T, A, SCALE)(TRIALS)
    for tc, c in zip(TRIALS, got, strict=True):
        tau = np.clip(T - tc, 0.0, None) / SCALE
        b = np.column_stack([tau**2, tau**3, tau**4])
        coef, *_ = np.linalg.lstsq(b, A, rcond=None)
        r = A - b @ coef
        assert abs(c - r @ r) <= 1e-8 * (1.0 + r @ r)


def test_signed_costs_equal_nnls_per_trial() -> None:
    # a trace whose best non-negative fit often has a coefficient at zero
    y = A - 2e9 * TAU**3
    got = signed_costs(T, y, SCALE)(TRIALS)
    for tc, c in zip(TRIALS, got, strict=True):
        tau = np.clip(T - tc, 0.0, None) / SCALE
        _, rnorm = nnls(np.column_stack([tau**2, tau**3]), y)
        assert abs(c - rnorm**2) <= 1e-8 * (1.0 + rnorm**2)


def test_the_search_finds_the_contact() -> None:
    t_c, rms, sd = fit_onset(T, A, 0.0, 0.0005, 0.0019, float(T[-1]), 0.5)
    assert abs(t_c - T_C) < 3 * sd + 1e-6
    assert 0 < sd < 5e-5
    assert 0.3 < rms < 0.8  # the residual is the 0.5 noise


def test_grain_spikes_are_left_out_of_the_onset() -> None:
    """Two grain pulses on the cone-entry rise: the plain fit no longer holds (its residual is the
    spikes'), the robust one does and finds the contact."""
    spiky = A.copy()
    for t_g in (0.0021, 0.0031):
        spiky += 400.0 * np.exp(-0.5 * ((T - t_g) / 6e-5) ** 2)
    plain = fit_onset(T, spiky, 0.0, 0.0005, 0.0019, float(T[-1]), 0.5)
    assert plain[1] > HOLDS_SD * 0.5
    got = robust_onset(T, spiky, 0.0, 0.0005, 0.0019, float(T[-1]), 0.5)
    assert got is not None
    assert abs(got[0] - T_C) < 3 * got[2] + 1e-6
    assert got[1] <= HOLDS_SD * 0.5


def test_no_smooth_onset_gives_none() -> None:
    """Noise-free spikes alone (grains right at entry, no smooth rise): no onset is claimed."""
    y = RNG.normal(0.0, 0.5, T.size)
    for t_g in np.arange(0.0013, 0.0039, 0.0002):
        y += 300.0 * np.exp(-0.5 * ((T - t_g) / 3e-5) ** 2)
    assert robust_onset(T, y, 0.0, 0.0005, 0.0019, float(T[-1]), 0.5) is None


def test_a_lone_grain_at_entry_leaves_no_onset_even_without_the_rise_share() -> None:
    """One pulse at entry on noise: once its samples are left out, only noise is left, which a
    vanishing polynomial fits from any contact (a perturbed gravel's came out 2 ms early). No
    onset is claimed, even when the rule on the rise's share is waived."""
    rng = np.random.default_rng(11)
    y = rng.normal(0.0, 0.5, T.size) + 400.0 * np.exp(-0.5 * ((T - 0.0032) / 6e-5) ** 2)
    for need_rise in (True, False):
        assert robust_onset(T, y, 0.0, 0.0005, 0.0031, 0.0034, 0.5, need_rise) is None


def test_a_contact_before_the_window_is_searched_for_before_it() -> None:
    """The window starts after the contact (a late onset guess on a slow rise): the fit that
    stops on the window's start is made again from as far again before it, and finds it."""
    got = robust_onset(T, A, 0.0, 0.0015, 0.0019, float(T[-1]), 0.5)
    assert got is not None
    assert abs(got[0] - T_C) < 3 * got[2] + 1e-6
    assert got[0] < 0.0015
