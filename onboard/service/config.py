"""The service's configuration: a TOML file (examples/service.toml) overridden by CLI flags.

This module reads the config, probe and key files; everything else gets a ``ServiceConfig``.
Any problem is a ConfigError naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from onboard import bounds
from onboard.analysis.config import SAND_PHI_RANGE_DEG, parse_phi_range
from onboard.analysis.field import CPT_RATE_MPS, RateLaw, RateModel
from onboard.analysis.field_impact import FieldSettings
from onboard.analysis.uncertainty import ConstantsUncertainty
from onboard.configfiles import (
    load_probe_file,
    load_signing_key,
    probe_from_dict,
    read_toml,
    uncertainty_from_dict,
)
from onboard.detect import WATER_REST_WINDOW_S, DetectorConfig
from onboard.errors import ConfigError
from onboard.link.imu import ImuConfig
from onboard.physics.medium import AIR, Medium, medium_named
from onboard.physics.params import Probe
from onboard.service.identity import IdentityConfig
from onboard.service.ingest import IngestConfig
from onboard.service.params import Settings

Addr = tuple[str, int]

#: The probe of examples/probe_paper.toml (Johnson et al. 2008), when no probe is configured.
PAPER_PROBE = Probe(8.0, 0.051, 30.0, 0.4, friction_coefficient=0.3, k0=0.5)
SOURCES = ("auto", "batch", "highres_imu")
MEDIA = ("auto", "water", "air")


@dataclass(frozen=True, slots=True)
class ServiceConfig:
    """Everything ``onboard run`` needs. Addresses are (host, port); ``gcs`` empty means: answer
    the peers seen on the GCS socket; ``gcs_bind`` equal to ``probe_bind`` means one socket for
    both links. ``recordings`` None: do not record. Times in s."""

    settings: Settings
    system_id: int = 1
    component_id: int = 191
    probe_bind: Addr = ("127.0.0.1", 14580)
    gcs: tuple[Addr, ...] = (("127.0.0.1", 14550),)
    gcs_bind: Addr = ("127.0.0.1", 0)
    recordings: Path | None = Path("recordings")
    signing_key: bytes | None = field(default=None, repr=False)  # never printed
    require_signed_samples: bool = False
    source: str = "auto"
    sensor_id: int = 0
    ingest: IngestConfig = field(default_factory=IngestConfig)
    identity: IdentityConfig = field(default_factory=IdentityConfig)  # the probe's ids (None: learn)
    heartbeat_period_s: float = 1.0
    probe_silent_s: float = 3.0
    worker_queue: int = 4
    exit_after_impacts: int | None = None
    duration_s: float | None = None
    medium: Medium = AIR  # water: the drops descend through water (onboard.physics.medium)
    #: the probe file's stated 1-sd uncertainty of mu, K0 and the gain (defaults where absent)
    uncertainty: ConstantsUncertainty = field(default_factory=ConstantsUncertainty)
    #: the field outputs of every full report (profile step, medium, N_kt), as ``onboard analyze``'s
    field_settings: FieldSettings = field(default_factory=FieldSettings)
    #: the friction angles a sand's phi is reported within (deg), as ``onboard analyze --phi-range``
    phi_range_deg: tuple[float, float] = SAND_PHI_RANGE_DEG
    #: a board with several ranges: sensor id -> full scale (g); empty: one sensor, ``sensor_id``
    sensor_ranges: tuple[tuple[int, float], ...] = ()

    def __post_init__(self) -> None:
        for name in ("system_id", "component_id"):
            v = getattr(self, name)
            if not 1 <= v <= 255:
                raise ConfigError(name, f"must be 1..255, got {v}")
        if self.source not in SOURCES:
            raise ConfigError("source", f"must be one of {', '.join(SOURCES)}, got {self.source!r}")
        if self.source == "highres_imu" and self.identity.fixed is None:
            raise ConfigError("source", "highres_imu needs the probe's ids: set probe_system_id and "
                                        "probe_component_id (an autopilot streams HIGHRES_IMU too)")
        if not 0 <= self.sensor_id <= 65535:
            raise ConfigError("sensor_id", f"must be 0..65535, got {self.sensor_id}")
        if not 1 <= self.worker_queue <= 64:
            raise ConfigError("worker_queue", f"must be 1..64, got {self.worker_queue}")
        if self.exit_after_impacts is not None and self.exit_after_impacts < 1:
            raise ConfigError("exit_after_impacts", f"must be >= 1, got {self.exit_after_impacts}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ConfigError("duration_s", f"must be > 0 s, got {self.duration_s}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ConfigError("key", "a signing key is 32 bytes")
        ids = [i for i, _ in self.sensor_ranges]
        if len(set(ids)) != len(ids):
            raise ConfigError("sensor_ranges", f"a sensor id twice: {ids}")
        scales = [g for _, g in self.sensor_ranges]
        if len(set(scales)) != len(scales):
            raise ConfigError("sensor_ranges", f"two sensors of one range: {scales} g")
        if len(self.sensor_ranges) == 1:
            raise ConfigError("sensor_ranges", "one range is no stitching: give two or more, or "
                                               "sensor_id alone")
        if self.sensor_ranges and self.source == "highres_imu":
            raise ConfigError("sensor_ranges", "ranges come in sample batches, not HIGHRES_IMU")

    @property
    def shared_socket(self) -> bool:
        """One UDP socket for the probe and the GCS (behind mavlink-router or MAVProxy)."""
        return self.gcs_bind == self.probe_bind


def parse_addr(field_name: str, text: str) -> Addr:
    """``HOST:PORT`` -> (host, port); ConfigError(field_name) if malformed."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(field_name, f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def load_key(path: str | Path) -> bytes:
    """A MAVLink 2 signing key file (see onboard.configfiles.load_signing_key)."""
    return load_signing_key(path, "key")


_SERVICE_KEYS = {"system_id", "component_id", "probe_bind", "gcs", "gcs_bind", "recordings",
                 "key_file", "require_signed_samples", "source", "sensor_id", "probe_file",
                 "exit_after_impacts", "duration_s", "reorder_window", "probe_system_id",
                 "probe_component_id", "sensor_ranges"}  # fmt: skip
_DETECTOR_KEYS = {"trigger_g", "pre_s", "rest_window_s", "rest_tol_g", "max_impact_s",
                  "rest_hold_s"}
_IMU_KEYS = {"rate_hz", "axis", "instance", "sign", "scale_mps2", "batch_len"}
_ANALYSIS_KEYS = {"gravity_mps2", "rho0_kgm3", "profile_step_m", "medium", "rho_w_kgm3", "n_kt",
                  "rate_law", "rate_k", "v_ref_mps", "unit_weight_knm3", "buoyancy_share", "phi_range_deg"}


def _section(d: dict[str, Any], name: str, allowed: set[str]) -> dict[str, Any]:
    sec = d.get(name, {})
    if not isinstance(sec, dict):
        raise ConfigError(name, "must be a table")
    for key in sec:
        if key not in allowed:
            raise ConfigError(f"{name}.{key}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    return sec


def _typed(where: str, value: Any, kind: type) -> Any:
    ok = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool))
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not ok:
        raise ConfigError(where, f"must be a {kind.__name__}, got {value!r}")
    return value


def _probe_id(svc: dict[str, Any], key: str) -> int | None:
    """A probe id key: None if absent or 0 (learn it)."""
    v = _typed(key, svc.get(key, 0), int)
    return None if v == 0 else int(v)


def parse_sensor_ranges(where: str, value: Any) -> tuple[tuple[int, float], ...]:
    """Sensor id -> full scale (g): ``"0:18,1:250"`` (the flag) or a TOML table ``{0 = 18.0,
    1 = 250.0}`` (keys as strings); ConfigError(where) for a bad id or a range out of bounds."""
    if isinstance(value, str):
        items: list[tuple[Any, Any]] = []
        for part in filter(None, (x.strip() for x in value.split(","))):
            sid, sep, g = part.partition(":")
            if not sep:
                raise ConfigError(where, f"expected SENSOR_ID:RANGE_G pairs, got {part!r}")
            items.append((sid.strip(), g.strip()))
    elif isinstance(value, dict):
        items = list(value.items())
    else:
        raise ConfigError(where, f"must be a table of sensor id = range (g), got {value!r}")
    out = []
    for sid, g in items:
        try:
            i, full = int(sid), float(g)
        except (TypeError, ValueError):
            raise ConfigError(where, f"sensor {sid!r}: expected a whole id and a range in g, "
                                     f"got {g!r}") from None
        if not 0 <= i <= 65535:
            raise ConfigError(where, f"sensor id must be 0..65535, got {i}")
        out.append((i, bounds.check("range_g", full, f"{where} (sensor {i})")))
    return tuple(sorted(out, key=lambda x: x[1]))


def _field_settings(ana: dict[str, Any]) -> FieldSettings:
    """The field outputs' settings, with ``onboard analyze``'s defaults and ranges."""

    def num(key: str, default: float) -> float:
        return float(_typed(f"analysis.{key}", ana.get(key, default), float))

    step = bounds.check("profile_step_m", num("profile_step_m", 0.01))
    n_kt = bounds.check("n_kt", num("n_kt", 12.0))
    medium = _typed("analysis.medium", ana.get("medium", "auto"), str)
    if medium not in MEDIA:
        raise ConfigError("medium", f"must be one of {', '.join(MEDIA)}, got {medium!r}")
    law = _typed("analysis.rate_law", ana.get("rate_law", "log"), str)
    if law not in {r.value for r in RateLaw}:
        raise ConfigError("rate_law", f"must be one of {', '.join(r.value for r in RateLaw)}, got {law!r}")
    try:
        rate = RateModel(RateLaw(law), num("rate_k", 1.0), num("v_ref_mps", CPT_RATE_MPS))
    except ValueError as e:
        raise ConfigError("rate_k" if "strain-rate" in str(e) else "v_ref_mps", str(e)) from None
    unit = ana.get("unit_weight_knm3")
    uw = None if unit is None else num("unit_weight_knm3", 0.0)
    if uw is not None and not 0.0 < uw <= 30.0:
        raise ConfigError("unit_weight_knm3", f"must be within (0, 30] kN/m^3, got {uw:g}")
    share = num("buoyancy_share", 0.0)
    if not 0.0 <= share <= 0.95:
        raise ConfigError("buoyancy_share", f"must be within [0, 0.95], got {share:g}")
    return FieldSettings(medium=None if medium == "auto" else medium, rate=rate, n_kt=n_kt,
                         unit_weight_npm3=None if uw is None else uw * 1e3, profile_step_m=step,
                         buoyancy_share=share)


def config_from_dict(d: dict[str, Any], overrides: dict[str, Any], base_dir: Path) -> ServiceConfig:
    """Build the config from a parsed TOML ``d`` and CLI ``overrides`` (None values ignored).

    Override keys: the [service] keys, ``probe_file``, ``key_file``, and the [analysis] keys
    (``gravity_mps2``, ``rho0_kgm3``, ``medium`` (auto, air or water), ``rho_w_kgm3`` and the
    field outputs' ``profile_step_m``, ``n_kt``, ``rate_law``, ``rate_k``, ``v_ref_mps``,
    ``unit_weight_knm3``, ``buoyancy_share``; ``phi_range_deg``, "LO,HI" or a pair). Relative
    file paths in the TOML are taken from ``base_dir``.
    """
    for key in d:
        if key not in ("service", "probe", "detector", "imu", "analysis"):
            raise ConfigError(key, "unknown section (allowed: service, probe, detector, imu, analysis)")
    svc = dict(_section(d, "service", _SERVICE_KEYS))
    ana = dict(_section(d, "analysis", _ANALYSIS_KEYS))
    det = _section(d, "detector", _DETECTOR_KEYS)
    imu_d = _section(d, "imu", _IMU_KEYS)
    for k, v in overrides.items():
        if v is not None:
            (ana if k in _ANALYSIS_KEYS else svc)[k] = v
            if k in ("probe_file", "key_file"):
                svc[f"_{k}_cli"] = True

    def path(key: str) -> Path | None:
        if key not in svc or svc[key] in ("", None):
            return None
        p = Path(_typed(f"service.{key}", svc[key], str))
        return p if svc.get(f"_{key}_cli") or p.is_absolute() else base_dir / p

    probe_path = path("probe_file")
    if probe_path is not None and "probe" in d:
        raise ConfigError("probe", "give either [probe] or service.probe_file, not both")
    # the stated uncertainties of mu, K0 and the gain come with the probe, as onboard analyze
    # reads them: the same probe file gives the same intervals live and offline
    uncertainty = ConstantsUncertainty()
    if probe_path is not None:
        probe, uncertainty = load_probe_file(probe_path)
    elif "probe" in d:
        section = _section(d, "probe", set(d["probe"]))
        probe = probe_from_dict(section, where="[probe]")
        uncertainty = uncertainty_from_dict(section, where="[probe]")
    else:
        probe = PAPER_PROBE
    g = bounds.check("gravity_mps2", _typed("analysis.gravity_mps2", ana.get("gravity_mps2", 9.81), float))
    rho0 = bounds.check("rho0_kgm3", _typed("analysis.rho0_kgm3", ana.get("rho0_kgm3", 0.0), float))
    medium = medium_named(_typed("analysis.medium", ana.get("medium", "air"), str),
                          _typed("analysis.rho_w_kgm3", ana.get("rho_w_kgm3", 1025.0), float))
    det_kw = {k: _typed(f"detector.{k}", v, float) for k, v in det.items()}
    if medium.water:  # a longer rest (past the rebound) gives the bias under water, as analyze
        det_kw.setdefault("rest_window_s", WATER_REST_WINDOW_S)
    detector = DetectorConfig(gravity_mps2=g, **det_kw)
    imu = ImuConfig(**imu_d)
    settings = Settings(probe, detector, g, rho0 if rho0 > 0 else None, imu)
    gcs_raw = svc.get("gcs", ["127.0.0.1:14550"])
    if isinstance(gcs_raw, str):
        gcs_raw = [gcs_raw]
    gcs = tuple(parse_addr("gcs", _typed("service.gcs", a, str)) for a in gcs_raw)
    key_path = path("key_file")
    rec = svc.get("recordings", "recordings")
    recordings = None if rec in ("", None) else Path(_typed("service.recordings", rec, str))
    return ServiceConfig(
        settings=settings,
        system_id=_typed("system_id", svc.get("system_id", 1), int),
        component_id=_typed("component_id", svc.get("component_id", 191), int),
        probe_bind=parse_addr("probe_bind", svc.get("probe_bind", "127.0.0.1:14580")),
        gcs=gcs,
        gcs_bind=parse_addr("gcs_bind", svc.get("gcs_bind", "127.0.0.1:0")),
        recordings=recordings,
        signing_key=load_key(key_path) if key_path is not None else None,
        require_signed_samples=_typed("require_signed_samples",
                                      svc.get("require_signed_samples", False), bool),
        source=_typed("source", svc.get("source", "auto"), str),
        sensor_id=_typed("sensor_id", svc.get("sensor_id", 0), int),
        ingest=IngestConfig(window=_typed("reorder_window", svc.get("reorder_window", 8), int)),
        identity=IdentityConfig(_probe_id(svc, "probe_system_id"), _probe_id(svc, "probe_component_id")),
        exit_after_impacts=svc.get("exit_after_impacts"),
        duration_s=svc.get("duration_s"),
        medium=medium,
        uncertainty=uncertainty,
        field_settings=_field_settings(ana),
        phi_range_deg=parse_phi_range(ana.get("phi_range_deg", list(SAND_PHI_RANGE_DEG)),
                                      "analysis.phi_range_deg"),
        sensor_ranges=parse_sensor_ranges("sensor_ranges", svc.get("sensor_ranges", {})),
    )


def load_config(path: str | Path | None, overrides: dict[str, Any] | None = None) -> ServiceConfig:
    """Read ``path`` (None: defaults only) and apply ``overrides``."""
    d = read_toml(path) if path is not None else {}
    base = Path(path).resolve().parent if path is not None else Path.cwd()
    return config_from_dict(d, overrides or {}, base)
