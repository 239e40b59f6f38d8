"""Out-of-model and robustness drops (issue 10 items 6-7): two-layer ground, a rebound after the
stop, no rest at the end, a clipped peak, a slow onset (a loose surface skin)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from validation.batch import Screened, screen
from validation.distribution import G0_MPS2, GRAVITY, matrix_soil, sample

#: (kind, base strength law) in set order: 16 drops
PLAN: tuple[tuple[str, str], ...] = (
    ("layered", "cohesive"), ("layered", "cohesive"), ("layered", "frictional"),
    ("layered", "frictional"), ("rebound", "frictional"), ("rebound", "cohesive"),
    ("rebound", "frictional"), ("no_rest", "cohesive"), ("no_rest", "frictional"),
    ("no_rest", "cohesive"), ("clipped", "cohesive"), ("clipped", "frictional"),
    ("clipped", "cohesive"), ("slow_onset", "frictional"), ("slow_onset", "cohesive"),
    ("slow_onset", "frictional"))
CLIP_FULL_SCALE_G = 200.0
CLIP_MIN_RATIO = 1.15  # the smooth peak exceeds the full scale by at least this factor


@dataclass(frozen=True, slots=True)
class OomDrop:
    """A screened base drop, its kind and the kind's parameters (``params``, JSON-ready)."""

    base: Screened
    kind: str
    params: dict[str, Any] = field(default_factory=dict)


def _one(rng: np.random.Generator, kind: str, law: str, max_rounds: int = 200) -> OomDrop:
    for _ in range(max_rounds):
        s = sample(rng, law)
        if kind == "rebound":
            s = dataclasses.replace(s, body="earth", gravity_mps2=GRAVITY["earth"])
        if kind == "clipped":
            s = dataclasses.replace(s, full_scale_mps2=CLIP_FULL_SCALE_G * G0_MPS2)
        ok = screen([s])
        if not ok:
            continue
        b = ok[0]
        if kind == "clipped" and b.peak_mps2 < CLIP_MIN_RATIO * s.full_scale_mps2:
            continue
        return OomDrop(b, kind, _params(rng, kind, law, b))
    raise RuntimeError(f"no {kind} drop found in {max_rounds} draws")


def _params(rng: np.random.Generator, kind: str, law: str, b: Screened) -> dict[str, Any]:
    if kind == "layered":
        other = "frictional" if law == "cohesive" else "cohesive"
        return {"bottom": {k: float(f"{v:.6g}") for k, v in matrix_soil(rng, other).items()},
                "bottom_class": other,
                "z_interface_m": float(f"{rng.uniform(0.3, 0.7) * b.depth_m:.6g}")}
    if kind == "rebound":
        return {"v_up_mps": float(rng.uniform(0.1, 0.4)), "pulse_s": float(rng.uniform(2e-3, 4e-3))}
    if kind == "no_rest":
        return {"rest_s": float(rng.uniform(0.0005, 0.005))}
    if kind == "slow_onset":
        return {"onset_ramp_m": float(rng.uniform(0.01, 0.03))}
    return {}


def layered_plan(n: int) -> tuple[tuple[str, str], ...]:
    """``n`` two-layer drops, clay over sand and sand over clay in turn."""
    return tuple(("layered", "cohesive" if k % 2 == 0 else "frictional") for k in range(n))


def draw(rng: np.random.Generator, plan: tuple[tuple[str, str], ...] = PLAN) -> list[OomDrop]:
    return [_one(rng, kind, law) for kind, law in plan]
