"""Generate the committed acceptance set: ``python -m validation.make_set --out validation/set``.

main (item 3 distribution), perturbed (the main drops read by a sensor whose gain is off by a
normal 1 % draw, with mu and K0 in the probe file off by lognormal 20 % draws) and oom (out-of-model
and robustness drops). Writes NNN.csv, NNN.json (truth), NNN_probe.toml, NNN_probe_perturbed.toml,
NNN_perturbed.csv.gz, oNN.* and index.json.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from validation import oom
from validation.batch import Extras, Screened, run, screen
from validation.distribution import CLASSES, sample
from validation.setfiles import DropOut, write_drop, write_index
from validation.traces import FINE_DT_S, folder_mb, set_folder, set_parser

log = logging.getLogger(__name__)
DEFAULT_SEED = 20261216
CHUNK = 40  # drops per fine-step batch (memory: steps x CHUNK float32)


def draw_main(rng: np.random.Generator, n: int) -> list[Screened]:
    """n drops in equal shares of the four classes (mixed: half on clay, half on sand), by
    rejection; returned in a shuffled order."""
    groups = [("frictional", None), ("cohesive", None), ("gravel", None),
              ("mixed", "cohesive"), ("mixed", "frictional")]
    per_class = {c: n // 4 + (1 if i < n % 4 else 0) for i, c in enumerate(CLASSES)}
    quota = {("frictional", None): per_class["frictional"], ("cohesive", None): per_class["cohesive"],
             ("gravel", None): per_class["gravel"],
             ("mixed", "cohesive"): per_class["mixed"] // 2,
             ("mixed", "frictional"): per_class["mixed"] - per_class["mixed"] // 2}
    out: list[Screened] = []
    for cls, matrix in groups:
        got: list[Screened] = []
        for _ in range(100):
            need = quota[(cls, matrix)] - len(got)
            if need <= 0:
                break
            got += screen([sample(rng, cls, matrix) for _ in range(max(20, 4 * need))])[:need]
            log.info("%s/%s: %d of %d", cls, matrix, len(got), quota[(cls, matrix)])
        if len(got) < quota[(cls, matrix)]:
            raise RuntimeError(f"could not fill {cls}/{matrix}")
        out += got
    return [out[i] for i in rng.permutation(len(out))]


def fine_runs(drops: list[Screened], extras_of: Callable[[list[int]], Extras], dt_s: float,
              sink: Callable[[int, np.ndarray, float, float, list[tuple[Any, ...]]], None],
              t_max_floor_s: float = 0.0) -> None:
    """Run the drops at the fine step in batches of similar duration; ``sink(i, column, t_stop,
    depth, grain_log_rows)`` gets each drop's specific force. The screening run's stop time
    bounds each batch (a layered ground can last longer: ``t_max_floor_s``)."""
    order = sorted(range(len(drops)), key=lambda i: drops[i].t_stop_s)
    for k in range(0, len(order), CHUNK):
        idx = order[k:k + CHUNK]
        t_max = max(max(drops[i].t_stop_s for i in idx) * 1.2 + 0.01, t_max_floor_s)
        t0 = time.monotonic()
        r, pulses = run([drops[i].spec for i in idx], dt_s, extras_of(idx), record=True,
                        t_max_s=t_max)
        log.info("fine batch of %d (%.3f s of drop): %.1f s", len(idx), t_max, time.monotonic() - t0)
        assert r.specific_force is not None
        for j, i in enumerate(idx):
            if not r.stopped[j]:
                raise RuntimeError(f"drop {i} did not stop within {t_max} s")
            rows = [row for row in (pulses.log if pulses else []) if row[0] == j]
            sink(i, r.specific_force[:, j], float(r.t_stop_s[j]), float(r.depth_m[j]), rows)


def main(argv: list[str] | None = None) -> int:
    p = set_parser("python -m validation.make_set", __doc__, "validation/set", DEFAULT_SEED,
                   raw_description=False)
    p.add_argument("--n-main", type=int, default=120, help="main-set size (default 120)")
    p.add_argument("--no-oom", action="store_true", help="skip the out-of-model set")
    p.add_argument("--layered", type=int, default=0, metavar="N",
                   help="N two-layer drops in place of the out-of-model set (clay over sand and "
                        "sand over clay in turn)")
    p.add_argument("--dt", type=float, default=FINE_DT_S, help="fine step (s), at most 2e-6")
    p.add_argument("--noise-scale", type=float, default=1.0, metavar="K",
                   help="every drop's noise times K: a sensor quieter (K < 1) or louder than the "
                        "distribution's; the grains kept are still those visible at K = 1")
    p.add_argument("--adc-bits", type=int, default=16, metavar="N",
                   help="the ADC's bits over the full scale (default 16, the distribution's)")
    a = p.parse_args(argv)
    if not 0 < a.dt <= 2e-6:
        p.error(f"--dt: must be in (0, 2e-6] s, got {a.dt}")
    if not (a.noise_scale >= 0 and math.isfinite(a.noise_scale)):
        p.error(f"--noise-scale: must be a finite number >= 0, got {a.noise_scale}")
    if not 8 <= a.adc_bits <= 24:
        p.error(f"--adc-bits: must be in 8..24, got {a.adc_bits}")
    out = set_folder(a)
    t_start = time.monotonic()
    rng = np.random.default_rng(a.seed)
    drops = draw_main(rng, a.n_main)
    if a.layered < 0:
        p.error(f"--layered: must be >= 0, got {a.layered}")
    oom_drops = [] if a.no_oom else oom.draw(rng, oom.layered_plan(a.layered) if a.layered
                                             else oom.PLAN)
    t_drawn = time.monotonic()
    entries: list[dict[str, object]] = []

    def main_sink(i: int, col: np.ndarray, t_stop: float, depth: float, rows: list[tuple[Any, ...]]) -> None:
        entries.extend(write_drop(out, DropOut(f"{i:03d}", drops[i], col, t_stop, depth, rows,
                                               perturbed=True, noise_scale=a.noise_scale,
                                               adc_bits=a.adc_bits), a.dt))

    fine_runs(drops, lambda idx: Extras([drops[i].layout for i in idx],
                                        np.array([drops[i].min_accel_mps2 for i in idx])),
              a.dt, main_sink)
    bases = [d.base for d in oom_drops]

    def oom_extras(idx: list[int]) -> Extras:
        bottoms, z_int, ramp = [], [], []
        for i in idx:
            d = oom_drops[i]
            own = {"rho0_kgm3": d.base.spec.rho0_kgm3, "beta": d.base.spec.beta,
                   "sigma_c_pa": d.base.spec.sigma_c_pa, "phi_deg": d.base.spec.phi_deg}
            bottoms.append(d.params.get("bottom", own))
            z_int.append(d.params.get("z_interface_m", np.inf))
            ramp.append(d.params.get("onset_ramp_m", 1e-9))
        return Extras(bottom=bottoms, z_interface_m=np.array(z_int), onset_ramp_m=np.array(ramp))

    def oom_sink(i: int, col: np.ndarray, t_stop: float, depth: float, rows: list[tuple[Any, ...]]) -> None:
        d = oom_drops[i]
        entries.extend(write_drop(out, DropOut(f"o{i:02d}", d.base, col, t_stop, depth, rows,
                                               kind=d.kind, params=d.params,
                                               noise_scale=a.noise_scale, adc_bits=a.adc_bits),
                                       a.dt))

    if bases:
        fine_runs(bases, oom_extras, a.dt, oom_sink, t_max_floor_s=3.0)
    t_end = time.monotonic()
    entries.sort(key=lambda e: (str(e["subset"]), str(e["id"])))
    write_index(out, entries, seed=a.seed, argv=sys.argv if argv is None else ["make_set", *argv],
                seconds={"draw_and_screen": round(t_drawn - t_start, 1),
                         "fine_runs_and_files": round(t_end - t_drawn, 1),
                         "total": round(t_end - t_start, 1)}, dt_s=a.dt)
    n_by = {s: sum(1 for e in entries if e["subset"] == s) for s in ("main", "perturbed", "oom")}
    sys.stdout.write(f"wrote {n_by} to {out} ({folder_mb(out):.1f} MB) in {t_end - t_start:.0f} s "
                     f"(draw+screen {t_drawn - t_start:.0f} s)\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
