"""The service's MAVLink parameters: a fixed list of REAL32 values, validated as a whole (pure).

A set is accepted only if the probe, detector and IMU settings it produces still construct
(``Probe``, ``DetectorConfig``, ``ImuConfig`` raise ConfigError otherwise, and every continuous
value must lie within its physical bounds, :mod:`onboard.bounds`); a refused set leaves every value
as it was and says which field refused it, the value and the range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from onboard import bounds
from onboard.detect import DetectorConfig
from onboard.errors import ConfigError
from onboard.link.imu import ImuConfig
from onboard.physics.params import Probe


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter: MAVLink ``name`` (<= 16 chars), what it sets and in which units."""

    name: str
    description: str


#: The fixed list, in PARAM_VALUE index order.
PARAMS = (
    ParamSpec("PRB_MASS_KG", "probe mass, kg"),
    ParamSpec("PRB_DIAM_M", "probe diameter, m"),
    ParamSpec("PRB_CONE_DEG", "cone half angle, deg"),
    ParamSpec("PRB_AFT_LEN_M", "aftbody length, m"),
    ParamSpec("PRB_MU", "probe/soil friction coefficient"),
    ParamSpec("PRB_K0", "lateral-pressure ratio K0"),
    ParamSpec("GRAVITY", "gravity, m/s^2"),
    ParamSpec("RHO0_KGM3", "known in situ density, kg/m^3 (0 = unknown)"),
    ParamSpec("TRIG_G", "trigger threshold above the quiet level, g"),
    ParamSpec("REST_TOL_G", "rest tolerance around +g, g"),
    ParamSpec("REST_WIN_S", "rest window that closes an impact, s"),
    ParamSpec("PRE_S", "pre-trigger window kept, s"),
    ParamSpec("MAX_IMP_S", "longest impact before it is closed as no_rest, s"),
    ParamSpec("IMU_AXIS", "HIGHRES_IMU axis: 0 x, 1 y, 2 z"),
    ParamSpec("IMU_SIGN", "HIGHRES_IMU sign: +1 or -1"),
    ParamSpec("IMU_INST", "HIGHRES_IMU instance (id), 0 = IMU1"),
    ParamSpec("REST_HOLD_S", "rest held after the rest window, while it lasts, s"),
)
NAMES = tuple(p.name for p in PARAMS)
_AXES = ("x", "y", "z")


@dataclass(frozen=True, slots=True)
class Settings:
    """What the parameters configure: the probe, the detector, gravity (m/s^2), the known
    density (kg/m^3 or None) and the HIGHRES_IMU reading."""

    probe: Probe
    detector: DetectorConfig
    gravity_mps2: float
    rho0_kgm3: float | None
    imu: ImuConfig


@dataclass(frozen=True, slots=True)
class SetResult:
    """The outcome of a PARAM_SET: ``value`` now in force, ``error`` ("" if accepted)."""

    name: str
    value: float
    accepted: bool
    error: str = ""


def f32(x: float) -> float:
    """``x`` as it travels in a REAL32 PARAM_VALUE."""
    return float(np.float32(x))


def settings_to_values(s: Settings) -> dict[str, float]:
    p, d, imu = s.probe, s.detector, s.imu
    values = {
        "PRB_MASS_KG": p.mass_kg, "PRB_DIAM_M": p.diameter_m, "PRB_CONE_DEG": p.cone_half_angle_deg,
        "PRB_AFT_LEN_M": p.aftbody_length_m, "PRB_MU": p.friction_coefficient, "PRB_K0": p.k0,
        "GRAVITY": s.gravity_mps2, "RHO0_KGM3": s.rho0_kgm3 or 0.0, "TRIG_G": d.trigger_g,
        "REST_TOL_G": d.rest_tol_g, "REST_WIN_S": d.rest_window_s, "PRE_S": d.pre_s,
        "MAX_IMP_S": d.max_impact_s, "IMU_AXIS": float(_AXES.index(imu.axis)),
        "IMU_SIGN": imu.sign, "IMU_INST": float(imu.instance), "REST_HOLD_S": d.rest_hold_s,
    }  # fmt: skip
    return {k: float(v) for k, v in values.items()}


def values_to_settings(v: dict[str, float], imu_base: ImuConfig, probe_base: Probe | None = None
                       ) -> Settings:
    """Settings from parameter values; ConfigError names the parameter that does not fit. The
    probe's water keys (volume, drag coefficient: no parameter) come from ``probe_base``."""
    water = {} if probe_base is None else {"volume_m3": probe_base.volume_m3,
                                           "drag_coefficient": probe_base.drag_coefficient}
    try:
        probe = Probe(v["PRB_MASS_KG"], v["PRB_DIAM_M"], v["PRB_CONE_DEG"], v["PRB_AFT_LEN_M"],
                      v["PRB_MU"], v["PRB_K0"], **water)  # fmt: skip
    except ConfigError as e:
        raise ConfigError(_PROBE_FIELD.get(e.field, e.field), f"{e.field}: {e.message}") from None
    g = bounds.check("gravity_mps2", v["GRAVITY"], "GRAVITY")
    rho0 = bounds.check("rho0_kgm3", v["RHO0_KGM3"], "RHO0_KGM3")
    try:
        det = DetectorConfig(gravity_mps2=g, trigger_g=v["TRIG_G"], pre_s=v["PRE_S"],
                             rest_window_s=v["REST_WIN_S"], rest_tol_g=v["REST_TOL_G"],
                             max_impact_s=v["MAX_IMP_S"], rest_hold_s=v["REST_HOLD_S"])  # fmt: skip
    except ConfigError as e:
        raise ConfigError(_DETECTOR_FIELD.get(e.field, e.field), f"{e.field}: {e.message}") from None
    axis, inst = v["IMU_AXIS"], v["IMU_INST"]
    if axis not in (0.0, 1.0, 2.0):
        raise ConfigError("IMU_AXIS", f"must be 0 (x), 1 (y) or 2 (z), got {axis:g}")
    if not (math.isfinite(inst) and inst == int(inst)):
        raise ConfigError("IMU_INST", f"must be a whole number, got {inst:g}")
    try:
        imu = ImuConfig(rate_hz=imu_base.rate_hz, axis=_AXES[int(axis)], instance=int(inst),
                        sign=v["IMU_SIGN"], scale_mps2=imu_base.scale_mps2,
                        batch_len=imu_base.batch_len)  # fmt: skip
    except ConfigError as e:
        raise ConfigError(_IMU_FIELD.get(e.field, e.field), f"{e.field}: {e.message}") from None
    return Settings(probe, det, g, rho0 if rho0 > 0 else None, imu)


_PROBE_FIELD = {"mass_kg": "PRB_MASS_KG", "diameter_m": "PRB_DIAM_M",
                "cone_half_angle_deg": "PRB_CONE_DEG", "aftbody_length_m": "PRB_AFT_LEN_M",
                "friction_coefficient": "PRB_MU", "k0": "PRB_K0"}  # fmt: skip
_DETECTOR_FIELD = {"gravity_mps2": "GRAVITY", "trigger_g": "TRIG_G", "pre_s": "PRE_S",
                   "rest_window_s": "REST_WIN_S", "rest_tol_g": "REST_TOL_G",
                   "max_impact_s": "MAX_IMP_S", "rest_hold_s": "REST_HOLD_S"}  # fmt: skip
_IMU_FIELD = {"sign": "IMU_SIGN", "instance": "IMU_INST", "axis": "IMU_AXIS"}


class ParamTable:
    """The parameter values in force and the Settings they make. Values are kept exact (a probe
    file's 0.051 m stays 0.051 m); only the wire rounds them to float32 (:meth:`wire_value`)."""

    def __init__(self, settings: Settings) -> None:
        self._values = settings_to_values(settings)
        self._imu_base = settings.imu
        self._probe_base = settings.probe
        self.settings = values_to_settings(self._values, self._imu_base, self._probe_base)

    def __len__(self) -> int:
        return len(PARAMS)

    def index(self, name: str) -> int:
        """The index of ``name`` in the list, -1 if unknown."""
        return NAMES.index(name) if name in NAMES else -1

    def value(self, name: str) -> float:
        return self._values[name]

    def wire_value(self, name: str) -> float:
        """The value as a REAL32 PARAM_VALUE carries it."""
        return f32(self._values[name])

    def items(self) -> list[tuple[int, str, float]]:
        """(index, name, value) of every parameter, in order."""
        return [(i, n, self._values[n]) for i, n in enumerate(NAMES)]

    def as_dict(self) -> dict[str, float]:
        return dict(self._values)

    def set(self, name: str, value: float) -> SetResult:
        """Try ``name`` = ``value``: accepted (Settings updated) or refused (nothing changes)."""
        if name not in self._values:
            return SetResult(name, math.nan, False, f"{name}: unknown parameter")
        trial = dict(self._values)
        trial[name] = float(value)
        try:
            settings = values_to_settings(trial, self._imu_base, self._probe_base)
        except ConfigError as e:
            return SetResult(name, self._values[name], False, str(e))
        self._values = trial
        self.settings = settings
        return SetResult(name, trial[name], True)
