"""A sand's friction angle within the angles sands take (onboard.analysis.phi_range): the trace fixes
K0 tan(phi) only, so a K0 given 20 % off moves phi by up to 5 deg, past 45; the range bounds phi
where the data leave it there, and not where they outweigh it."""

from __future__ import annotations

import dataclasses
import functools
import gzip
import io
import math

import pytest
from committed_set import SET, truth_of

from onboard.analysis.config import AnalysisConfig, parse_phi_range
from onboard.analysis.inversion import StrengthLaw
from onboard.analysis.layers import Layer, TwoLayerFit
from onboard.analysis.phi_range import layers_in_range, phi_in_range
from onboard.analysis.pipeline import analyze_trace
from onboard.configfiles import load_probe_file
from onboard.detect import DetectorConfig
from onboard.errors import ConfigError
from onboard.report import SoilClass, SoilReport
from onboard.tracefile import read_trace_csv

SAND = (27.0, 45.0)


def _perturbed_report(drop: str, phi_range: tuple[float, float]) -> tuple[SoilReport, float]:
    """The report of a committed drop read with its perturbed probe file (K0 and mu off by their
    lognormal 20 % draw), and the true phi."""
    truth = truth_of(drop)
    text = gzip.decompress((SET / f"{drop}_perturbed.csv.gz").read_bytes()).decode()
    t, a = read_trace_csv(io.StringIO(text))
    probe, unc = load_probe_file(SET / f"{drop}_probe_perturbed.toml")
    g = truth["gravity_mps2"]
    cfg = AnalysisConfig(probe, g, resimulate=False, uncertainty=unc, phi_range_deg=phi_range)
    reports = [x.report for x in analyze_trace(t, a, cfg, DetectorConfig(gravity_mps2=g))]
    assert len(reports) == 1
    return reports[0], float(truth["phi_deg"])


def test_a_k0_given_low_reads_phi_past_the_sands_range_and_the_range_bounds_it() -> None:
    # 099: a sand of phi 44.9 deg whose probe file gives K0 6 % low and mu off too: the fit reads
    # 48.3 deg, its 90 % interval [38.0, 58.8]
    wide, truth = _perturbed_report("099", (27.0, 60.0))
    assert wide.soil_class is SoilClass.FRICTIONAL
    assert wide.phi_deg is not None and 47.0 < wide.phi_deg < 50.0
    sand, _ = _perturbed_report("099", SAND)
    assert sand.phi_deg == 45.0 and abs(sand.phi_deg - truth) < abs(wide.phi_deg - truth)
    lo, hi = sand.intervals["phi_deg"]
    assert hi == 45.0 and lo == pytest.approx(wide.intervals["phi_deg"][0]) and lo <= truth <= hi
    # nothing else of the report moves
    same = dataclasses.replace(sand, phi_deg=wide.phi_deg,
                               intervals={**sand.intervals, "phi_deg": wide.intervals["phi_deg"]})
    assert same == wide


def _sand(phi: float, interval: list[float] | None, cls: SoilClass = SoilClass.FRICTIONAL
          ) -> SoilReport:
    report = _wide_099()
    iv = {k: v for k, v in report.intervals.items() if k != "phi_deg"}
    if interval is not None:
        iv["phi_deg"] = interval
    return dataclasses.replace(report, phi_deg=phi, soil_class=cls, intervals=iv)


@functools.cache
def _wide_099() -> SoilReport:
    """A real frictional report to vary (the range wide enough to leave it as fitted)."""
    return _perturbed_report("099", (27.0, 60.0))[0]


def test_inside_the_range_only_the_interval_is_cut() -> None:
    r = phi_in_range(_sand(38.0, [30.0, 47.0]), SAND, 0.2)
    assert (r.phi_deg, r.intervals["phi_deg"]) == (38.0, [30.0, 45.0])
    r = phi_in_range(_sand(29.0, [20.0, 38.0]), SAND, 0.2)
    assert (r.phi_deg, r.intervals["phi_deg"]) == (29.0, [27.0, 38.0])


def test_a_fit_on_its_own_bound_gets_k0s_spread_before_the_range_cuts() -> None:
    # a fit ending on phi's bound (50 deg) moves nothing when K0 is refitted: its interval is
    # narrow; K0's 20 % alone spans tan(phi) by exp(+-1.645 x 0.2)
    r = phi_in_range(_sand(50.0, [49.0, 51.0]), SAND, 0.2)
    lo = math.degrees(math.atan(math.tan(math.radians(50.0)) * math.exp(-1.6449 * 0.2)))
    assert r.phi_deg == 45.0
    assert r.intervals["phi_deg"] == [pytest.approx(lo), 45.0] and 40.0 < lo < 41.0


def test_data_that_outweigh_the_range_are_kept() -> None:
    # K0 stated exact, the interval wholly past 45: the data say so, not the prior
    r = phi_in_range(_sand(48.0, [47.0, 49.0]), SAND, 0.0)
    assert (r.phi_deg, r.intervals["phi_deg"]) == (48.0, [47.0, 49.0])
    # with K0's 20 % the same fit reaches into the range: bounded
    assert phi_in_range(_sand(48.0, [47.0, 49.0]), SAND, 0.2).phi_deg == 45.0


def test_other_classes_and_missing_intervals() -> None:
    r = _sand(48.0, [40.0, 56.0], SoilClass.GRAVEL)  # a gravel's angles reach 48 (Das)
    assert phi_in_range(r, SAND, 0.2) is r
    r = phi_in_range(_sand(47.0, None), SAND, 0.2)
    assert r.phi_deg == 45.0 and "phi_deg" not in r.intervals


@pytest.mark.parametrize("value", ["45,27", "x", "10,95", [27.0], "nan,45"])
def test_a_bad_range_is_a_config_error(value: object) -> None:
    with pytest.raises(ConfigError, match="phi"):
        parse_phi_range(value, "--phi-range")
    assert parse_phi_range("27,50", "--phi-range") == (27.0, 50.0)


def test_a_frictional_layer_is_held_in_the_range_as_a_report_is() -> None:
    def layer(law: StrengthLaw, phi: float, iv: tuple[float, float]) -> Layer:
        return Layer(0.0, 0.1, law, 1700.0, 1600.0, 0.06, 0.0, phi, (0.0, 0.0), {"phi_deg": iv})

    two = TwoLayerFit((layer(StrengthLaw.FRICTIONAL, 48.0, (40.0, 56.0)),
                       layer(StrengthLaw.COHESIVE, 0.0, (0.0, 0.0))), 0.1, 50.0, 12.0)
    top, bottom = layers_in_range(two, SAND, 0.2).layers
    # (K0's own spread about 48 reaches lower than the fit's interval: 38.6)
    lo = math.degrees(math.atan(math.tan(math.radians(48.0)) * math.exp(-1.6449 * 0.2)))
    assert (top.phi_deg, top.intervals["phi_deg"]) == (45.0, (pytest.approx(lo), 45.0))
    assert bottom == two.layers[1]
