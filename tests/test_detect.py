"""Impact detection on a stream, a block at a time."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.detect import DetectorConfig, ImpactDetector, count_missing, detect_impacts
from onboard.impact import Flag
from onboard.physics import Probe
from sim_sitl.presets import get_preset
from sim_sitl.sensor_presets import get_sensor
from sim_sitl.synth import synthesize

PROBE = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)
# PINNED to the former quiet sensor (issue 10): un-pin once the analysis is robust to noise
QUIET = get_sensor("ideal_quiet")


def _stream(presets: list[str], v0: float = 8.0) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Several impacts back to back on one continuous time base."""
    ts, as_, contacts = [], [], []
    t0 = 0.0
    for i, name in enumerate(presets):
        tr = synthesize(get_preset(name), PROBE, v0, sensor=QUIET, seed=10 + i, pre_s=0.1,
                        post_s=0.2)  # PINNED: QUIET (see above)
        ts.append(tr.t_s + t0)
        as_.append(tr.accel_mps2)
        contacts.append(tr.truth["t_contact_s"] + t0)
        t0 = float(ts[-1][-1]) + 1.0 / 20000
    return np.concatenate(ts), np.concatenate(as_), contacts


@pytest.mark.parametrize("block", [1, 29, 115, 4096, 10**6])
def test_same_impacts_whatever_the_block_size(block: int) -> None:
    t, a, contacts = _stream(["frictional", "cohesive", "gravel"])
    imps = detect_impacts(t, a, DetectorConfig(), block=block)
    assert len(imps) == 3
    for imp, tc in zip(imps, contacts, strict=True):
        # the trigger comes within a few ms after contact; the window holds the pre-trigger part
        assert 0 <= imp.t_s[imp.i_contact] - tc < 0.01
        assert imp.t_s[0] < tc - 0.05
        assert not imp.flags
    assert [i.impact_id for i in imps] == [1, 2, 3]


def test_steady_descent_reads_g_before_contact() -> None:
    tr = synthesize(get_preset("frictional"), PROBE, 5.0, descent="steady", seed=3)
    imps = detect_impacts(tr.t_s, tr.accel_mps2, DetectorConfig())
    assert len(imps) == 1
    assert abs(imps[0].t_s[imps[0].i_contact] - tr.truth["t_contact_s"]) < 0.02


def test_record_ending_while_moving_is_flagged_no_rest() -> None:
    tr = synthesize(get_preset("frictional"), PROBE, 8.0, seed=1)
    stop = tr.truth["t_stop_s"]
    keep = tr.t_s < stop - 0.01
    imps = detect_impacts(tr.t_s[keep], tr.accel_mps2[keep], DetectorConfig())
    assert len(imps) == 1 and Flag.NO_REST in imps[0].flags


def test_gaps_are_counted() -> None:
    tr = synthesize(get_preset("cohesive"), PROBE, 8.0, seed=2)
    i0 = int(np.searchsorted(tr.t_s, tr.truth["t_contact_s"] + 0.01))
    t = np.delete(tr.t_s, np.s_[i0:i0 + 57])
    a = np.delete(tr.accel_mps2, np.s_[i0:i0 + 57])
    assert count_missing(t) == 57
    imp = detect_impacts(t, a, DetectorConfig())[0]
    assert imp.missing_samples == 57 and Flag.SAMPLES_MISSING in imp.flags


def test_memory_is_bounded_while_idle() -> None:
    det = ImpactDetector(DetectorConfig(pre_s=0.05))
    rng = np.random.default_rng(0)
    for k in range(200):  # 10 s of hanging at 20 kHz, in 50 ms blocks
        t = (k * 1000 + np.arange(1000)) / 20000
        assert det.push(t, 9.81 + 0.05 * rng.standard_normal(1000)) == []
    held = det.held_samples
    assert held <= 2 * 1000 + 0.05 * 20000


def test_bad_samples_are_dropped_not_raised() -> None:
    det = ImpactDetector(DetectorConfig())
    t = np.arange(100) / 20000
    a = np.full(100, 9.81)
    a[10] = np.nan
    assert det.push(t, a) == []
    assert det.push(t, a) == []  # time going backwards: ignored


def test_config_refuses_bad_values() -> None:
    from onboard.errors import ConfigError
    with pytest.raises(ConfigError, match="trigger_g"):
        DetectorConfig(trigger_g=-1.0)


def test_the_impact_does_not_depend_on_how_the_stream_is_cut_into_blocks() -> None:
    """Live, a loop iteration feeds whatever arrived; a file goes in 4096-sample blocks. The
    impact the analysis gets (window, trigger, stop) must be the same either way."""
    tr = synthesize(get_preset("gravel"), PROBE, 6.0, sensor=QUIET, seed=4, pre_s=0.3)  # PINNED
    cfg = DetectorConfig()
    ref = detect_impacts(tr.t_s, tr.accel_mps2, cfg, block=4096)
    rng = np.random.default_rng(2)
    for _ in range(3):
        det = ImpactDetector(cfg)
        got = []
        i = 0
        while i < tr.t_s.size:
            n = int(rng.choice([1, 115, 230, 1000]))
            got += det.push(tr.t_s[i:i + n], tr.accel_mps2[i:i + n])
            i += n
        # the trace ends within the rest held after the stop: the end of the stream closes it
        assert got == [] and det.collecting
        last = det.flush()
        assert last is not None and Flag.NO_REST not in last.flags
        got.append(last)
        assert len(got) == len(ref) == 1
        a, b = got[0], ref[0]
        assert (a.i_contact, a.i_stop) == (b.i_contact, b.i_stop)
        assert np.array_equal(a.t_s, b.t_s) and np.array_equal(a.accel_mps2, b.accel_mps2)


@pytest.mark.parametrize("noise_g", [0.3, 2.0])
def test_noisy_stream_cut_any_way_gives_the_same_impacts(noise_g: float) -> None:
    """A noisy sensor (the free-fall trigger is 0.5 g) neither triggers on its own noise nor misses
    the rest, and the impacts are the same samples whatever the block size (live = offline)."""
    t, a, contacts = _stream(["frictional", "cohesive"], v0=15.0)
    rng = np.random.default_rng(5)
    a = a + rng.normal(0.0, noise_g * 9.80665, a.size) + 0.3
    ref = None
    for block in (1, 7, 115, 4096, 10**6):
        imps = detect_impacts(t, a, DetectorConfig(), block=block)
        assert len(imps) == 2
        for imp, tc in zip(imps, contacts, strict=True):
            assert 0 <= imp.t_s[imp.i_contact] - tc < 0.005
            assert Flag.NO_REST not in imp.flags
        got = [(i.t_s, i.accel_mps2, i.i_contact, i.i_stop) for i in imps]
        if ref is None:
            ref = got
            continue
        for (t1, a1, c1, s1), (t2, a2, c2, s2) in zip(ref, got, strict=True):
            assert np.array_equal(t1, t2) and np.array_equal(a1, a2) and (c1, s1) == (c2, s2)


def test_rest_is_found_around_plus_g_and_the_bias_on_the_moon() -> None:
    """On the Moon a 0.49 m/s^2 bias is 30 % of g; at 50 kHz a 30 ms rest window holds 1500
    samples of 0.1 g noise (validation/stress_set s04): the rest is looked for around g plus the
    bias the free fall shows, with a per-sample bound that noise alone seldom passes in so many
    samples, so the impact closes at its rest, not as no_rest."""
    import json
    from pathlib import Path

    from onboard.tracefile import read_trace_csv
    d = Path(__file__).resolve().parents[1] / "validation" / "stress_set"
    truth = json.loads((d / "s04.json").read_text())
    t, a = read_trace_csv(d / "s04.csv")
    imps = detect_impacts(t, a, DetectorConfig(gravity_mps2=truth["gravity_mps2"]))
    assert len(imps) == 1 and Flag.NO_REST not in imps[0].flags
    assert abs(imps[0].t_s[imps[0].i_stop] - truth["t_stop_s"]) < 0.005


def test_rest_centre_and_sample_bound() -> None:
    from onboard.detect_rest import rest_center_mps2, sample_sd
    assert rest_center_mps2(1.625, 0.49) == pytest.approx(1.625 + 0.49)  # free fall: the bias
    assert rest_center_mps2(9.81, 9.81 - 0.3) == 9.81  # a hang or a descent: +g
    assert rest_center_mps2(9.81, 3.0) == pytest.approx(9.81 + 1.0)  # at most 1 m/s^2 moved
    assert rest_center_mps2(9.81, float("nan")) == 9.81
    assert sample_sd(10) == 4.5 and 4.9 < sample_sd(1500) < 5.3


def test_a_slide_through_a_weak_layer_is_not_rest() -> None:
    """Clay over a soft sand (validation/set o01): through the sand the probe slides at about
    constant speed and reads about +g for over 100 ms, but the reading climbs as the sand's
    strength grows with depth: no rest window passes the trend test until the probe stops."""
    import json
    from pathlib import Path

    from onboard.tracefile import read_trace_csv
    d = Path(__file__).resolve().parents[1] / "validation" / "set"
    truth = json.loads((d / "o01.json").read_text())
    t, a = read_trace_csv(d / "o01.csv")
    (imp,) = detect_impacts(t, a, DetectorConfig(gravity_mps2=truth["gravity_mps2"]))
    assert abs(imp.t_s[imp.i_stop] - truth["t_stop_s"]) < 0.005  # it closed at 0.072 s before


def test_a_rest_has_no_trend() -> None:
    from onboard.detect_rest import rest_windows
    rng = np.random.default_rng(1)
    flat = 9.81 + 0.1 * rng.standard_normal(300)
    ramp = flat + np.linspace(-0.5, 0.5, 300)  # 1 m/s^2 over the window, mean still +g
    assert rest_windows(flat, 300, 9.81, 0.3, 0.49).size == 1
    assert rest_windows(ramp, 300, 9.81, 0.3, 0.49).size == 0
    assert rest_windows(ramp, 300, 9.81, 0.3).size == 1  # without the trend test it passed
    assert rest_windows(ramp[::-1].copy(), 300, 9.81, 0.3, 0.49).size == 1  # a falling reading: settling


def _rest_then(tail_s: float, knock_at_s: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """A drop into sand, then ``tail_s`` of rest (a 5 g knock at ``knock_at_s`` after the stop)."""
    tr = synthesize(get_preset("frictional"), PROBE, 8.0, sensor=QUIET, seed=1, post_s=tail_s)  # PINNED
    a = tr.accel_mps2.copy()
    stop = float(tr.truth["t_stop_s"])
    if knock_at_s is not None:
        a[int(np.searchsorted(tr.t_s, stop + knock_at_s))] += 5.0 * 9.80665
    return tr.t_s, a, stop


def test_the_rest_is_held_after_the_window_for_rest_hold_s() -> None:
    """The impact closes rest_hold_s of samples after its rest window, by push alone, with the
    rest's start where the window found it; rest_hold_s = 0 closes at the window."""
    t, a, stop = _rest_then(0.6)
    rate = 1.0 / float(np.median(np.diff(t)))
    at_once = DetectorConfig(rest_hold_s=0.0)
    det = ImpactDetector(DetectorConfig())
    (held,) = det.push(t, a)
    assert not det.collecting
    (short,) = detect_impacts(t, a, at_once)
    assert (held.i_contact, held.i_stop) == (short.i_contact, short.i_stop)
    assert abs(float(held.t_s[held.i_stop]) - stop) < 0.005 and not held.flags
    # the record: the 30 ms window, then 0.3 s held, counted in samples
    assert held.t_s.size - short.t_s.size == round(0.3 * rate)
    np.testing.assert_array_equal(held.accel_mps2[:short.t_s.size], short.accel_mps2)


def test_a_knock_ends_the_hold_and_is_left_out() -> None:
    t, a, stop = _rest_then(0.6, knock_at_s=0.15)
    (imp, *rest) = detect_impacts(t, a, DetectorConfig())
    knock = int(np.searchsorted(t, stop + 0.15))
    assert imp.t_s[-1] == t[knock - 1] and not imp.flags
    # the knock is an event of its own, triggered at once (the analysis leaves it out: no drop)
    (knocked,) = rest
    assert knocked.t_s[knocked.i_contact] == t[knock]


def test_a_stream_ending_in_the_hold_closes_as_rested() -> None:
    t, a, _ = _rest_then(0.15)
    det = ImpactDetector(DetectorConfig())
    assert det.push(t, a) == [] and det.holding
    imp = det.flush()
    assert imp is not None and Flag.NO_REST not in imp.flags and imp.t_s[-1] == t[-1]
    assert not det.collecting and det.flush() is None


@pytest.mark.parametrize("block", [7, 40, 115, 4096])
def test_a_reading_that_stops_varying_ends_the_hold_where_it_began(block: int) -> None:
    """A replay pads the stream with exact +g after a file (a stuck sensor reads alike): no rest
    of the drop, so the held rest ends where the equal readings began, however the stream is
    cut (runs that span blocks included)."""
    t, a, stop = _rest_then(0.6)
    end = int(np.searchsorted(t, stop + 0.1))
    a = a.copy()
    a[end:] = 9.81  # exact, no noise
    det = ImpactDetector(DetectorConfig())
    got = []
    for i in range(0, t.size, block):
        got += det.push(t[i:i + block], a[i:i + block])
    (imp,) = got
    assert imp.t_s[-1] == t[end - 1] and not imp.flags
    np.testing.assert_array_equal(imp.accel_mps2[-5:], a[end - 5:end])
