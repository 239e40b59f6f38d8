"""Speed and accuracy of the fast inversion against a straightforward output-error fit.

Both fit the same synthetic 20 kHz traces of 0.08-0.12 s impacts (the paper's probe in sand and
clay at 10-16 m/s), on one core. The baseline is scipy.optimize.least_squares around the forward simulation
(onboard.physics.simulate) on the measured kinematics' time grid, started from a generic soil.

    .venv/bin/python bench/bench_inversion.py [--traces 12] [--baseline-traces 4]
        [--set validation/set [--layered]]

With --set it also times the two-layer fit inside each whole analysis (where model_misfit is
flagged) and prints the inversion with it included where it runs (item 8 of issue 10).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from onboard.analysis import pipeline  # noqa: E402
from onboard.analysis.fitdata import prepare  # noqa: E402
from onboard.analysis.inversion import StrengthLaw, invert  # noqa: E402
from onboard.analysis.kinematics import measure  # noqa: E402
from onboard.analysis.pipeline import AnalysisConfig, analyze_impact  # noqa: E402
from onboard.detect import DetectorConfig, detect_impacts  # noqa: E402
from onboard.physics import Probe, Soil, simulate  # noqa: E402
from sim_sitl.synth import synthesize  # noqa: E402

PROBE = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)


def traces(n: int) -> list[tuple[Soil, StrengthLaw, float, object]]:
    """n traces whose penetration lasts 0.08-0.12 s (the issue's "0.1 s impact"), alternately
    frictional and cohesive."""
    rng = np.random.default_rng(5)
    out: list[tuple[Soil, StrengthLaw, float, object]] = []
    while len(out) < n:
        if len(out) % 2 == 0:
            soil = Soil(rng.uniform(1650, 1750), rng.uniform(0.014, 0.03), 0.0, rng.uniform(38, 46))
            law = StrengthLaw.FRICTIONAL
        else:
            soil = Soil(rng.uniform(1650, 1800), rng.uniform(0.015, 0.04), rng.uniform(5e3, 15e3), 0.0)
            law = StrengthLaw.COHESIVE
        v0 = rng.uniform(10, 16)
        tr = synthesize(soil, PROBE, v0, seed=100 + len(out))
        if 0.08 <= tr.truth["duration_s"] <= 0.12:
            out.append((soil, law, v0, tr))
    return out


def set_traces(set_dir: str, n: int, subset: str = "main"
               ) -> list[tuple[Soil, StrengthLaw, Probe, float, object]]:
    """n sand and clay traces of the independent acceptance set (validation/set, realistic sensor):
    (true soil, its law, the probe, gravity, the trace as t_s/accel_mps2). ``subset`` "oom": its
    two-layer grounds instead (the top layer's soil and law), where the two-layer fit runs."""
    from types import SimpleNamespace

    from onboard.configfiles import load_probe
    from onboard.tracefile import read_trace_csv
    from validation.score import load_subset

    entries, truths = load_subset(set_dir, subset)
    out = []
    for e in entries:
        t = truths[e["id"]]
        cls = t["layers"][0]["class"] if t["soil_class"] == "layered" else t["soil_class"]
        if cls not in ("frictional", "cohesive") or (subset == "oom") != (t["soil_class"] == "layered"):
            continue
        law = StrengthLaw.FRICTIONAL if cls == "frictional" else StrengthLaw.COHESIVE
        ts, a = read_trace_csv(Path(set_dir) / e["csv"])
        soil = Soil(t["rho0_kgm3"], t["beta"], t["sigma_c_pa"], t["phi_deg"])
        out.append((soil, law, load_probe(Path(set_dir) / e["probe"]), t["gravity_mps2"],
                    SimpleNamespace(t_s=ts, accel_mps2=a)))
        if len(out) == n:
            break
    return out


def output_error_fit(data, law: StrengthLaw, v0: float, g: float,  # type: ignore[no-untyped-def]
                     probe: Probe = PROBE) -> tuple[float, float]:
    """least_squares on (log beta, rho_f, strength) with a forward simulation per evaluation."""
    t, a = data.t_s, data.accel_mps2

    def soil_of(p: np.ndarray) -> Soil:
        beta, rho_f, s = math.exp(p[0]), p[1], p[2]
        rho0 = rho_f * (1 - beta)
        if law is StrengthLaw.FRICTIONAL:
            return Soil(rho0, beta, 0.0, min(max(s, 0.0), 60.0))
        return Soil(rho0, beta, max(s, 0.0) * 1e3, 0.0)

    def resid(p: np.ndarray) -> np.ndarray:
        r = simulate(probe, soil_of(p), v0, g, weight=True, dt_out_s=2e-5, rtol=1e-7)
        model = np.interp(t, r.t_s, r.specific_force_mps2, right=g)
        return (model - a) * np.sqrt(data.weight)

    p0 = np.array([math.log(0.05), 1700.0, 35.0 if law is StrengthLaw.FRICTIONAL else 30.0])
    lo = [math.log(0.003), 600.0, 0.0]
    hi = [math.log(0.6), 1915.0, 60.0 if law is StrengthLaw.FRICTIONAL else 5000.0]
    sol = least_squares(resid, p0, bounds=(lo, hi), x_scale=[0.3, 100.0, 5.0], max_nfev=300)
    s = soil_of(sol.x)
    return s.beta, s.rho_f_kgm3


class _timed:
    """While entered, the pipeline's two-layer fit is timed into ``out`` (s per call): the bench
    wraps the module attribute the pipeline calls, so the analysis itself reads no clock."""

    def __init__(self, out: list[float]) -> None:
        self.out = out
        self.orig = pipeline.fit_two_layers

    def __enter__(self) -> None:
        def timed(*args, **kwargs):  # type: ignore[no-untyped-def]
            t0 = time.perf_counter()
            try:
                return self.orig(*args, **kwargs)
            finally:
                self.out.append(time.perf_counter() - t0)

        pipeline.fit_two_layers = timed

    def __exit__(self, *exc: object) -> None:
        pipeline.fit_two_layers = self.orig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--traces", type=int, default=12)
    ap.add_argument("--baseline-traces", type=int, default=4)
    ap.add_argument("--set", default=None, metavar="DIR",
                    help="take sand and clay traces of this acceptance set (validation/set) instead")
    ap.add_argument("--layered", action="store_true",
                    help="with --set: its two-layer grounds (the out-of-model subset) instead")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    fast_t, fast_err, base_t, base_err, n_samples, dur = [], [], [], [], [], []
    cases = (set_traces(args.set, args.traces, "oom" if args.layered else "main") if args.set else
             [(soil, law, PROBE, 9.81, tr) for soil, law, _v0, tr in traces(args.traces)])
    whole_t: list[float] = []
    two_t: list[float] = []  # the two-layer fit's time in each whole analysis (0: it did not run)
    timed_two = _timed(two_t)
    for i, (soil, law, probe, g, tr) in enumerate(cases):
        imp = detect_impacts(tr.t_s, tr.accel_mps2, DetectorConfig(gravity_mps2=g))[0]
        m = measure(imp, g, probe.cone_length_m)
        data = prepare(m.kinematics, probe, m.kinematics.accel_mps2)
        n_samples.append(m.kinematics.t_s.size)
        dur.append(m.duration_s)
        invert(data, probe, g, law)  # warm-up
        reps = []
        for _ in range(7):
            t0 = time.perf_counter()
            res = invert(data, probe, g, law)
            reps.append(time.perf_counter() - t0)
        cfg = AnalysisConfig(probe, g, resimulate=False)
        n_two = len(two_t)
        t0 = time.perf_counter()
        with timed_two:
            analyze_impact(imp, cfg)  # the whole analysis: classes, intervals, constants, layers
        whole_t.append(time.perf_counter() - t0)
        two_t[n_two:] = [sum(two_t[n_two:])]  # one figure per drop (0.0 where it did not run)
        fast_t.append(statistics.median(reps))
        fast_err.append(abs(res.rho_f_kgm3 / soil.rho_f_kgm3 - 1))
        if i < args.baseline_traces:
            t0 = time.perf_counter()
            _, rho_f = output_error_fit(data, law, m.impact_velocity_mps, g, probe)
            base_t.append(time.perf_counter() - t0)
            base_err.append(abs(rho_f / soil.rho_f_kgm3 - 1))
    where = f" of {args.set}" if args.set else " at 20 kHz"
    print(f"{len(fast_t)} traces{where}, impacts {min(dur) * 1e3:.0f}-{max(dur) * 1e3:.0f} ms, "
          f"{min(n_samples)}-{max(n_samples)} samples each, one core")
    print(f"fast inversion:    median {statistics.median(fast_t) * 1e3:.2f} ms "
          f"(max {max(fast_t) * 1e3:.2f} ms), median rho_f error {100 * statistics.median(fast_err):.2f} %")
    ran = [x for x in two_t if x > 0]
    with_two = [a + b for a, b in zip(fast_t, two_t, strict=True)]
    print(f"two-layer fit:     ran on {len(ran)} of {len(two_t)} (where model_misfit is flagged)"
          + (f", median {statistics.median(ran) * 1e3:.1f} ms (max {max(ran) * 1e3:.1f} ms) there"
             if ran else ""))
    print(f"inversion with the two-layer fit where it runs: median "
          f"{statistics.median(with_two) * 1e3:.2f} ms (budget 5 ms)")
    print(f"whole analysis:    median {statistics.median(whole_t) * 1e3:.1f} ms "
          f"(max {max(whole_t) * 1e3:.1f} ms): detection to report, both laws, grains, the "
          "constants' refits, layers where they run")
    if base_t:
        print(f"output-error fit:  median {statistics.median(base_t) * 1e3:.0f} ms on {len(base_t)} "
              f"traces, median rho_f error {100 * statistics.median(base_err):.2f} %")
        sub = fast_t[: len(base_t)]
        print(f"speed-up on the same traces: x{statistics.median(base_t) / statistics.median(sub):.0f}")


if __name__ == "__main__":
    main()
