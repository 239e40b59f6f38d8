"""Why a trace gave no impact, and whether its values look like g (pure: arrays in, one line out).

``onboard analyze`` prints "no impact found" with the likeliest cause, so that a user whose log is
fine but read the wrong way round learns what to change: an accelerometer whose axis reads
deceleration (and rest) as negative, values in g under a header that says m/s^2, a log that starts
inside the impact, only knocks, or a rise that stays under the trigger."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from onboard.detect_config import DetectorConfig
from onboard.units import G0_MPS2

FloatArray = NDArray[np.float64]

#: a fall below the quiet level this many times the rise above it (and past the trigger) is an
#: impact read with the axis inverted: noise and a rebound make no such one-sided excursion
INVERTED_RATIO = 3.0
#: a level within this share of g / 9.80665 is +g read in g, not m/s^2
G_UNITS_TOL = 0.3
#: the share of the trace (at most EDGE_MAX_S) at either end whose level tells where it starts (in
#: the impact?) and ends (at rest, which reads +g)
EDGE_SHARE, EDGE_MAX_S = 0.1, 0.02


def why_no_impact(t_s: FloatArray, accel_mps2: FloatArray, cfg: DetectorConfig,
                  knocks: int = 0) -> str:
    """One line (no trailing period) on why the detector found no impact in this trace (s, m/s^2
    positive toward the tail, as the analysis reads it). ``knocks``: events the analysis set aside
    as not an impact (handling)."""
    t, a = np.asarray(t_s, dtype=float), np.asarray(accel_mps2, dtype=float)
    if a.size < 2:
        return f"{a.size} sample(s): too few to hold an impact"
    g = cfg.gravity_mps2
    level = float(np.median(a))  # where most of it sits: a free fall's 0, a rest's +g
    n_edge = _edge_samples(t)
    first, last = float(np.median(a[:n_edge])), float(np.median(a[-n_edge:]))
    rise, fall = float(a.max()) - level, level - float(a.min())
    trig = cfg.trigger_mps2(level)
    if fall > trig and fall > INVERTED_RATIO * max(rise, 0.0):
        end = f", and it ends at {last / G0_MPS2:+.2f} g" if last < -0.5 * abs(g) else ""
        return (f"the largest excursion is downward ({float(a.min()) / G0_MPS2:+.1f} g, the largest "
                f"rise {rise / G0_MPS2:+.1f} g){end}: the accelerometer reads deceleration as "
                f"negative; soilprobe reads it, and rest, as positive: give --invert-axis")
    units = next((x for x in (last, level) if g_units_level(x, g)), None)
    hint = "" if units is None else (
        f"; the values look like g, not m/s^2 (it rests at {units:.3f} against g = {g:g}): "
        f"a CSV in g names its column accel_g")
    if knocks:
        return f"{knocks} event(s) too slow to penetrate, set aside as knocks (handling){hint}"
    near = cfg.free_fall_trigger_g * G0_MPS2
    if abs(first) > near and abs(first - g) > near:  # neither a free fall's 0 nor a hang's +g
        return (f"the trace starts inside the impact (its first {1e3 * (t[n_edge - 1] - t[0]):.0f} "
                f"ms read {first / G0_MPS2:.1f} g): the detector needs quiet samples before contact "
                f"(free fall or hanging)")
    return (f"the largest rise above the quiet level ({_signed(level / G0_MPS2)} g) is "
            f"{rise / G0_MPS2:.2f} g, under the trigger's {trig / G0_MPS2:g} g"
            + (hint or " (--trigger-g sets the trigger above a resting level)"))


def g_units_level(level_mps2: float, gravity_mps2: float) -> bool:
    """Does a level that should be +g (m/s^2) read g / 9.80665 instead: values in g?"""
    want = abs(gravity_mps2) / G0_MPS2
    return abs(level_mps2 - want) <= G_UNITS_TOL * want


def g_units_note(t_s: FloatArray, accel_mps2: FloatArray, gravity_mps2: float) -> str | None:
    """A note where the trace ends (its last EDGE_SHARE, at most EDGE_MAX_S: the rest) reading
    g / 9.80665 rather than g, the values in g under a header that says m/s^2; else None. (The
    detector may still find "impacts" in such a trace, on a scale 9.8 times too small.)"""
    t, a = np.asarray(t_s, dtype=float), np.asarray(accel_mps2, dtype=float)
    if a.size < 2:
        return None
    last = float(np.median(a[-_edge_samples(t):]))
    if not g_units_level(last, gravity_mps2):
        return None
    return (f"the trace ends reading {last:.3f} m/s^2 against g = {gravity_mps2:g}: the values "
            f"look like g, not m/s^2 (a CSV in g names its column accel_g)")


def _signed(x: float) -> str:
    return f"{round(x, 2) + 0.0:+.2f}"  # no "-0.00"


def _edge_samples(t: FloatArray) -> int:
    dt = float(np.median(np.diff(t)))
    return max(int(min(EDGE_SHARE * (t[-1] - t[0]), EDGE_MAX_S) / max(dt, 1e-12)), 1)


