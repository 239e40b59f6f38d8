"""What one recording holds: an impact, its analysis, the raw batches and the context."""

from __future__ import annotations

from dataclasses import dataclass, field

from onboard.analysis.result import ImpactAnalysis
from onboard.impact import Impact
from onboard.samples import SampleBatch


@dataclass(frozen=True, slots=True)
class LogLine:
    """One line of the service's log: ``time_s`` on the receiver's clock (s), ``level`` a Python
    level name (INFO, WARNING...), ``logger`` the logger's name."""

    time_s: float
    level: str
    logger: str
    message: str


@dataclass(frozen=True, slots=True)
class ImpactRecord:
    """Everything written to one MCAP file.

    ``batches`` are the raw batches as received, covering the impact window including the
    pre-trigger window (free fall) and the rest after the stop. ``params`` are the parameters in
    force (SI, names with units). ``metadata`` holds strings such as ``software_version``,
    ``model_reading`` ("paper"), ``dialect_version`` and ``host``.
    """

    impact: Impact
    analysis: ImpactAnalysis
    batches: tuple[SampleBatch, ...]
    params: dict[str, float] = field(default_factory=dict)
    log_lines: tuple[LogLine, ...] = ()
    metadata: dict[str, str] = field(default_factory=dict)
