"""The sensor model does what it says: noise level, bias and gain, quantisation, saturation, filter."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.errors import ConfigError
from onboard.physics import Probe
from onboard.units import G0_MPS2
from sim_sitl.presets import get_preset
from sim_sitl.sensor import SensorModel
from sim_sitl.synth import synthesize

PROBE = Probe(8.0, 0.051, 30.0, 0.4)


def rest_segment(tr, margin_s: float = 0.005) -> np.ndarray:
    """Samples after the stop, clear of the filter's ringing."""
    return tr.accel_mps2[tr.t_s > tr.truth["t_stop_s"] + margin_s]


@pytest.mark.parametrize(("field", "kwargs"), [
    ("rate_hz", {"rate_hz": 500.0}),
    ("rate_hz", {"rate_hz": 200e3}),
    ("noise_rms_g", {"noise_rms_g": -0.1}),
    ("scale_error", {"scale_error": 0.7}),
    ("full_scale_g", {"full_scale_g": 0.0}),
    ("bits", {"bits": 17}),
    ("lowpass_hz", {"rate_hz": 10e3, "lowpass_hz": 6e3}),
    ("bias_mps2", {"bias_mps2": float("nan")}),
])
def test_validation_names_the_field(field: str, kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError) as e:
        SensorModel(**kwargs)  # type: ignore[arg-type]
    assert e.value.field == field


@pytest.mark.parametrize("noise_g", [0.02, 0.1])
def test_noise_rms_on_rest_segment(noise_g: float) -> None:
    tr = synthesize(get_preset("cohesive"), PROBE, 8.0, sensor=SensorModel(noise_rms_g=noise_g),
                    seed=4, post_s=0.1)
    rest = rest_segment(tr)
    assert rest.size > 1500
    assert rest.std() / G0_MPS2 == pytest.approx(noise_g, rel=0.10)


def test_bias_and_scale_error_on_rest_and_free_fall() -> None:
    s = SensorModel(noise_rms_g=0.02, bias_mps2=0.5, scale_error=0.01)
    tr = synthesize(get_preset("frictional"), PROBE, 6.0, 9.81, sensor=s, seed=1, post_s=0.1)
    rest = rest_segment(tr)
    assert rest.mean() == pytest.approx(9.81 * 1.01 + 0.5, abs=0.02)
    fall = tr.accel_mps2[tr.t_s < tr.truth["t_contact_s"] - 0.002]
    assert fall.mean() == pytest.approx(0.5, abs=0.02)


def test_quantisation_step_is_full_scale_over_2_15() -> None:
    s = SensorModel(full_scale_g=200.0)
    assert s.lsb_mps2 == pytest.approx(200.0 * G0_MPS2 / 2**15)
    tr = synthesize(get_preset("gravel_medium"), PROBE, 10.0, sensor=s, seed=2)
    assert tr.lsb_mps2 == s.lsb_mps2
    assert tr.counts.dtype == np.int16
    np.testing.assert_array_equal(tr.accel_mps2, tr.counts.astype(np.float64) * tr.lsb_mps2)
    steps = np.unique(np.abs(np.diff(tr.counts.astype(np.int64))))
    assert steps[steps > 0].min() == 1  # consecutive codes occur: the step is one lsb


def test_coarse_adc_shows_its_steps() -> None:
    s = SensorModel(full_scale_g=400.0, bits=10, noise_rms_g=0.0)
    x = np.linspace(-5.0, 5.0, 2001)
    out = s.digitize(x, np.random.default_rng(0))
    lsb = 400.0 * G0_MPS2 / 2**9
    assert out.lsb_mps2 == pytest.approx(lsb)
    assert np.max(np.abs(out.accel_mps2 - x)) <= 0.5 * lsb + 1e-12
    assert set(np.round(np.diff(np.unique(out.accel_mps2)) / lsb).astype(int)) == {1}


def test_saturation_clips_at_full_scale() -> None:
    s = SensorModel(full_scale_g=20.0, noise_rms_g=0.01)
    tr = synthesize(get_preset("cohesive"), PROBE, 12.0, sensor=s, seed=0)
    assert tr.truth["peak_decel_g"] > 40.0
    top = 2**15 - 1
    assert tr.counts.max() == top
    assert tr.accel_mps2.max() == pytest.approx(top * s.lsb_mps2)
    assert tr.accel_mps2.max() <= 20.0 * G0_MPS2
    assert tr.truth["saturated_samples"] == np.count_nonzero(tr.counts == top)
    assert tr.truth["saturated_samples"] > 20
    low = s.digitize(np.array([-1e6, 1e6]), np.random.default_rng(0))
    assert low.counts.tolist() == [-(2**15), top]


def test_filter_has_unit_dc_gain_and_known_delay() -> None:
    s = SensorModel(rate_hz=20e3)
    taps = s.filter_taps()
    assert taps.size % 2 == 1
    assert taps.sum() == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(taps, taps[::-1])
    assert s.group_delay_s == pytest.approx((taps.size - 1) / 2 / s.highrate_hz)


@pytest.mark.parametrize("compensate", [True, False])
def test_step_shows_at_its_time_or_after_the_group_delay(compensate: bool) -> None:
    s = SensorModel(rate_hz=20e3, noise_rms_g=0.0, compensate_delay=compensate)
    t0 = 0.010 + 17e-6
    out = s.sample(lambda t: np.where(t >= t0, 100.0 * G0_MPS2, 0.0), 0.02,
                   np.random.default_rng(0))
    half = 50.0 * G0_MPS2
    i = int(np.argmax(out.accel_mps2 >= half))
    a0, a1 = out.accel_mps2[i - 1], out.accel_mps2[i]
    t_cross = out.t_s[i - 1] + (half - a0) / (a1 - a0) / s.rate_hz
    expected = t0 if compensate else t0 + s.group_delay_s
    assert abs(t_cross - expected) < 5e-6


def test_anti_alias_filter_rejects_above_nyquist() -> None:
    s = SensorModel(rate_hz=10e3, noise_rms_g=0.0)
    amp = 100.0 * G0_MPS2
    out = s.sample(lambda t: amp * np.sin(2 * np.pi * 7e3 * t), 0.05, np.random.default_rng(0))
    assert np.abs(out.accel_mps2).max() < 2e-3 * amp
    passband = s.sample(lambda t: amp * np.sin(2 * np.pi * 2e3 * t), 0.05, np.random.default_rng(0))
    rms = np.sqrt(np.mean(passband.accel_mps2[100:-100] ** 2))
    assert rms * np.sqrt(2.0) == pytest.approx(amp, rel=0.01)
