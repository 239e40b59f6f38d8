"""The detector's bulk quiet path (whole level windows of a block at once) finds exactly what the
window-by-window path finds, however the stream is cut: the same impacts, samples, trigger and
stop indices, flags, and the same levels and noise along the way."""

from __future__ import annotations

import numpy as np
import pytest

from onboard import detect_levels
from onboard.detect import DetectorConfig, ImpactDetector
from onboard.detect_levels import median, split_noise, window_stats
from onboard.impact import Impact
from onboard.physics import Probe
from onboard.units import G0_MPS2
from sim_sitl.bluedrop_log import DropSpec, synthesize_drop
from sim_sitl.presets import get_preset
from sim_sitl.sensor_presets import get_sensor
from sim_sitl.synth import synthesize

PROBE = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)
RATE_HZ = 20000.0


def _air_stream() -> tuple[np.ndarray, np.ndarray]:
    """20 kHz on a noisy part: hanging at rest, knocks, four drops of different soils each after
    its free fall (and a steady descent), a slow onset (a rise of 2.5 g over 60 ms, never a jump of
    the trigger), rest between, a few samples lost and one NaN."""
    rng = np.random.default_rng(7)
    g = 9.81
    parts: list[np.ndarray] = []

    def rest(seconds: float) -> None:
        parts.append(np.full(int(seconds * RATE_HZ), g) + rng.normal(0.0, 0.05 * G0_MPS2,
                                                                     int(seconds * RATE_HZ)))

    rest(0.5)
    knocks = np.full(int(0.3 * RATE_HZ), g) + rng.normal(0.0, 0.05 * G0_MPS2, int(0.3 * RATE_HZ))
    for i, amp_g in zip((1000, 2500, 4100), (2.0, 5.0, 12.0), strict=True):  # 1 ms knocks
        knocks[i:i + 20] += amp_g * G0_MPS2
    parts.append(knocks)
    sensor = get_sensor("piezoresistive_500g")
    for k, (name, descent) in enumerate((("frictional", "free_fall"), ("cohesive", "free_fall"),
                                          ("gravel", "steady"), ("mixed", "free_fall"))):
        tr = synthesize(get_preset(name), PROBE, 6.0 + k, sensor=sensor, seed=20 + k, pre_s=0.3,
                        post_s=0.2, descent=descent)
        parts.append(tr.accel_mps2)
        rest(0.25 + 0.05 * k)
    n = int(0.06 * RATE_HZ)
    ramp = g + np.concatenate([np.linspace(0.0, 2.5 * G0_MPS2, n), np.full(n, 2.5 * G0_MPS2),
                               np.linspace(2.5 * G0_MPS2, 0.0, n)])
    parts.append(ramp + rng.normal(0.0, 0.05 * G0_MPS2, ramp.size))
    rest(0.4)
    a = np.concatenate(parts)
    t = np.arange(a.size) / RATE_HZ
    lost = np.r_[30000:30037, 61000:61200]
    t, a = np.delete(t, lost), np.delete(a, lost)
    a[45000] = np.nan
    return t, a


def _water_stream() -> tuple[np.ndarray, np.ndarray]:
    """The 2 kHz water drop of test_live_equals_offline: deck knocks, release, descent at +1 g, a
    slow onset in soft mud, rebound, rest, recovery."""
    log = synthesize_drop(DropSpec(v_impact_mps=4.0), seed=11)
    rng = np.random.default_rng(3)
    a = log.specific_force_g * G0_MPS2 + rng.normal(0.0, 0.015 * G0_MPS2, log.specific_force_g.size)
    return np.arange(a.size) / 2000.0, a


def _cuts(n: int, sizes: list[int] | str) -> list[tuple[int, int]]:
    if sizes == "random":
        rng = np.random.default_rng(n)
        out, i = [], 0
        while i < n:
            k = int(rng.choice([1, 13, 115, 400, 1150, 7000, 58880]))
            out.append((i, min(n, i + k)))
            i += k
        return out
    assert isinstance(sizes, list)
    (b,) = sizes
    return [(i, min(n, i + b)) for i in range(0, n, b)]


def _run(t: np.ndarray, a: np.ndarray, cuts: list[tuple[int, int]], bulk: bool
         ) -> tuple[list[Impact], list[tuple[float, float, list[float], float | None, int, float | None]]]:
    """The impacts, and the detector's level state after every push."""
    det = ImpactDetector(DetectorConfig(), bulk=bulk)
    imps: list[Impact] = []
    states = []
    for i, j in cuts:
        imps += det.push(t[i:j], a[i:j])
        q = det._quiet  # noqa: SLF001
        states.append((q.level, q.noise, list(q.recent), q.step,
                       det._to_level, det._armed_at))  # noqa: SLF001
    last = det.flush()
    return imps + ([last] if last is not None else []), states


def _same(got: list[Impact], ref: list[Impact]) -> None:
    assert len(got) == len(ref)
    for x, y in zip(got, ref, strict=True):
        assert (x.impact_id, x.i_contact, x.i_stop, x.flags, x.missing_samples, x.sample_rate_hz) == \
            (y.impact_id, y.i_contact, y.i_stop, y.flags, y.missing_samples, y.sample_rate_hz)
        assert np.array_equal(x.t_s, y.t_s) and np.array_equal(x.accel_mps2, y.accel_mps2)


@pytest.fixture(scope="module")
def streams() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    t, a = _air_stream()
    # the same on a 12-bit ADC over +-500 g: a step of 2.4 m/s^2 over 0.5 m/s^2 of noise, most
    # quiet samples on one code (the level windows' noise from their values near the median)
    step = 2 * 500 * G0_MPS2 / 4096
    coarse = np.rint(a / step) * step
    return {"air": (t, a), "water": _water_stream(), "coarse": (t, coarse)}


@pytest.mark.parametrize("stream", ["air", "water", "coarse"])
@pytest.mark.parametrize("sizes", [[1], [7], [115], [400], [401], [799], [4096], [58880], [10**7],
                                   "random"])
def test_bulk_finds_what_the_window_by_window_path_finds(
        streams: dict[str, tuple[np.ndarray, np.ndarray]], stream: str, sizes: list[int] | str,
        monkeypatch: pytest.MonkeyPatch) -> None:
    t, a = streams[stream]
    ref, _ = _run(t, a, _cuts(t.size, [4096]), bulk=False)
    calls = []
    real = detect_levels.window_stats

    def counting(x: np.ndarray, w: int, step: float = 0.0
                 ) -> tuple[list[float], list[float], list[float]]:
        calls.append(x.size // w)
        return real(x, w, step)

    monkeypatch.setattr("onboard.detect.window_stats", counting)
    cuts = _cuts(t.size, sizes)
    got, states = _run(t, a, cuts, bulk=True)
    monkeypatch.undo()
    _, ref_states = _run(t, a, cuts, bulk=False)
    _same(got, ref)
    # the same levels, noise, recent levels and trigger time after every push
    assert states == ref_states
    # air: the 5 g and 12 g knocks (the analysis tells them from impacts), four drops, the slow
    # onset, each with its whole pre_s window; water: the splash (a jump of 1.2 g from free fall)
    # and the slow onset in mud
    assert len(ref) == (2 if stream == "water" else 7)
    assert all(imp.i_contact == round(DetectorConfig().pre_s * imp.sample_rate_hz) for imp in ref)
    # the level windows went the bulk way, most of the quiet stream's when the blocks are long
    w = 40 if stream == "water" else 400
    assert sum(calls) > 0
    if min((j - i for i, j in cuts[:-1]), default=t.size) >= 4096:
        assert sum(calls) * w > 0.5 * t.size


def test_window_stats_equal_the_per_window_figures() -> None:
    rng = np.random.default_rng(1)
    for w in (16, 17, 40, 400, 401):
        x = rng.normal(9.81, 0.3, 7 * w)
        x[3 * w: 3 * w + w // 3] = 0.0  # a release inside one window
        peaks, levels, noises = window_stats(x, w)
        for k in range(7):
            win = x[k * w:(k + 1) * w]
            assert peaks[k] == float(win.max())
            assert levels[k] == median(win)
            assert noises[k] == split_noise(win)
    step = 0.5  # quantised over a step the noise does not cover: the per-window path's figures
    x = np.rint(rng.normal(9.81, 0.15, 7 * 400) / step) * step
    peaks, levels, noises = window_stats(x, 400, step)
    for k in range(7):
        win = x[k * 400:(k + 1) * 400]
        assert noises[k] == split_noise(win, step) and noises[k] >= step / np.sqrt(12)
