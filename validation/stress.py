"""The robustness envelope of issue 10 item 6, as a committed set of its own:

    python -m validation.stress --out validation/stress_set [--seed 20261220] [-v]

Drops of the item-3 distribution (probe, soil, speed, gravity) read by sensors at the edges item 6
names: 2, 5 and 50 kHz sampling; white noise at 60-100 % of min(1 % of the filtered peak, 3 g);
a bias of 0.3-0.5 m/s^2 of either sign; the gain off by 1-2 % of either sign (unknown to the
analysis: the probe file gives the true mu and K0 and no gain); 20-25 ms of free fall before
contact and 50-60 ms of rest after the stop. At 2 kHz a grain pulse (0.2-1 ms, at least three
samples) cannot be resolved, so the 2 kHz drops are sands and clays only.

The model, grains and sensor chain are this package's (refmodel, grains, sensor); nothing here
imports onboard/ or sim_sitl/.
"""

from __future__ import annotations

import dataclasses
import logging
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from validation.batch import Extras, Screened, screen
from validation.distribution import G0_MPS2, DropSpec, sample
from validation.make_set import fine_runs
from validation.sensor import anti_alias, decimation
from validation.setfiles import DropOut, truth_of, write_index
from validation.traces import (
    FINE_DT_S,
    fine_signal,
    folder_mb,
    probe_toml,
    read,
    sensor_of,
    set_folder,
    set_parser,
    write_csv,
    write_json,
)

log = logging.getLogger(__name__)
DEFAULT_SEED = 20261220
#: (sampling rate, classes, drops per class)
PLAN: tuple[tuple[float, tuple[str, ...], int], ...] = (
    (2000.0, ("frictional", "cohesive"), 8),
    (5000.0, ("frictional", "cohesive", "gravel", "mixed"), 4),
    (50000.0, ("frictional", "cohesive", "gravel", "mixed"), 4),
)
NOISE_CAP_G = 3.0
NOISE_FRAC = 0.01
BIAS_MPS2 = (0.3, 0.5)
GAIN_OFF = (0.01, 0.02)


def _sensor_edges(rng: np.random.Generator, s: DropSpec, fs: float) -> DropSpec:
    order = int(rng.choice([1, 2]))
    fc = rng.uniform(0.15, 0.3) * fs if order == 1 else rng.uniform(0.2, 0.4) * fs
    sign = float(rng.choice([-1.0, 1.0]))
    return dataclasses.replace(
        s, fs_hz=fs, aa_order=order, aa_fc_hz=float(fc),
        bias_mps2=sign * float(rng.uniform(*BIAS_MPS2)),
        free_fall_s=float(rng.uniform(0.020, 0.025)), rest_s=float(rng.uniform(0.050, 0.060)))


def draw(rng: np.random.Generator) -> list[tuple[Screened, float]]:
    """The screened drops of PLAN with their gain (true / nominal); the noise is set from each
    drop's screened peak."""
    out: list[tuple[Screened, float]] = []
    for fs, classes, n in PLAN:
        for cls in classes:
            got: list[Screened] = []
            for _ in range(200):
                if len(got) >= n:
                    break
                specs = [_sensor_edges(rng, sample(rng, cls), fs) for _ in range(20)]
                got += screen(specs)[:n - len(got)]
            if len(got) < n:
                raise RuntimeError(f"could not fill {cls} at {fs:.0f} Hz")
            for k in got:
                rms = float(rng.uniform(0.6, 1.0)) * min(NOISE_FRAC * k.peak_mps2,
                                                         NOISE_CAP_G * G0_MPS2)
                gain = 1.0 + float(rng.choice([-1.0, 1.0])) * float(rng.uniform(*GAIN_OFF))
                out.append((dataclasses.replace(k, noise_rms_mps2=rms, min_accel_mps2=5.0 * rms),
                            gain))
            log.info("%s at %.0f Hz: %d", cls, fs, n)
    return [out[i] for i in rng.permutation(len(out))]


def write_stress_drop(out: Path, d: DropOut, gain: float, dt_s: float) -> dict[str, Any]:
    s = d.drop.spec
    offset = int(np.random.default_rng(s.seed + 3).integers(0, decimation(dt_s, s.fs_hz)))
    fine, n_ff = fine_signal(s, d.column, d.t_stop_s, offset, s.rest_s, None, dt_s)
    sensor = sensor_of(s, d.drop.noise_rms_mps2, gain)
    t, a, clipped = read(fine, sensor, s.seed + 7, dt_s)
    peak_f = float(np.max(anti_alias(fine, dt_s, sensor)))
    truth = truth_of(d, n_ff * dt_s, sensor.to_dict(), peak_f, clipped)
    truth["stress"] = {"gain": gain}
    write_csv(out / f"{d.ident}.csv", t, a)
    (out / f"{d.ident}_probe.toml").write_text(probe_toml(s, comment="the true probe; gain unknown"))
    write_json(out / f"{d.ident}.json", truth)
    return {"id": d.ident, "subset": "stress", "csv": f"{d.ident}.csv", "truth": f"{d.ident}.json",
            "probe": f"{d.ident}_probe.toml", "soil_class": truth["soil_class"],
            "gravity_mps2": s.gravity_mps2, "oom_kind": None}


def main(argv: list[str] | None = None) -> int:
    a = set_parser("python -m validation.stress", __doc__, "validation/stress_set",
                   DEFAULT_SEED).parse_args(argv)
    out = set_folder(a)
    t0 = time.monotonic()
    drops = draw(np.random.default_rng(a.seed))
    t_drawn = time.monotonic()
    entries: list[dict[str, Any]] = []

    def sink(i: int, col: np.ndarray, t_stop: float, depth: float, rows: list[tuple[Any, ...]]) -> None:
        k, gain = drops[i]
        entries.append(write_stress_drop(out, DropOut(f"s{i:02d}", k, col, t_stop, depth, rows),
                                         gain, FINE_DT_S))

    fine_runs([k for k, _ in drops],
              lambda idx: Extras([drops[i][0].layout for i in idx],
                                 np.array([drops[i][0].min_accel_mps2 for i in idx])),
              FINE_DT_S, sink)
    t_end = time.monotonic()
    entries.sort(key=lambda e: str(e["id"]))
    write_index(out, entries, seed=a.seed,
                argv=["python -m validation.stress", *(sys.argv[1:] if argv is None else argv)],
                seconds={"draw_and_screen": round(t_drawn - t0, 1),
                         "fine_runs_and_files": round(t_end - t_drawn, 1),
                         "total": round(t_end - t0, 1)}, dt_s=FINE_DT_S,
                generator="validation.stress")
    sys.stdout.write(f"wrote {len(entries)} stress drops to {out} ({folder_mb(out):.1f} MB) in "
                     f"{t_end - t0:.0f} s\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
