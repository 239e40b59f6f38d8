"""Ground-station commands as small state machines (pure): set a parameter, list parameters, drop.

Each command is ticked with the current time (s, monotonic) and returns the messages to send now;
it is fed the station's events and says when it is ``done`` and what came of it (``result``).
Retries follow the MAVLink habit: about 1 s without an answer, up to ``attempts`` sends in all
(COMMAND_LONG with ``confirmation`` incremented each time).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from groundstation.errors import OptionError
from groundstation.station import AckReceived, Event, ParamValue
from onboard.link import control
from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect

#: The board's preset list, in order (its index is MAV_CMD_SOILPROBE_DROP_PRESET param 1). The same
#: order as sim_sitl.presets.PRESETS, which a test checks.
DROP_PRESETS = ("frictional", "cohesive", "gravel_fine", "gravel_medium", "mixed", "layered")
PRESET_ALIASES = {"gravel": "gravel_medium", "sand": "frictional", "clay": "cohesive"}
#: PARAM_VALUE.param_index of an answer to a PARAM_SET or a read by name may be anything; only
#: indices below param_count count for the list.
_MAX_READS_PER_ROUND = 32


def preset_index(name: str) -> int:
    """The board's index of a preset name or alias (or a whole number given as text)."""
    key = PRESET_ALIASES.get(name, name)
    if key in DROP_PRESETS:
        return DROP_PRESETS.index(key)
    if name.isdigit():
        return int(name)
    valid = ", ".join([*DROP_PRESETS, *PRESET_ALIASES])
    raise OptionError("--drop", f"unknown preset {name!r} (valid: {valid}, or an index)")


class Command(Protocol):
    @property
    def done(self) -> bool: ...

    @property
    def result(self) -> ParamSetResult | ParamListResult | DropResult | None: ...

    def tick(self, now_s: float) -> list[Any]: ...

    def on_event(self, event: Event, now_s: float) -> None: ...


class _Retry:
    """When to (re)send: at once, then every ``retry_s`` until ``attempts`` sends; ``expired``
    ``retry_s`` after the last one."""

    def __init__(self, retry_s: float, attempts: int) -> None:
        self.retry_s, self.attempts = retry_s, attempts
        self.sent = 0
        self.last_s: float | None = None

    def due(self, now_s: float) -> bool:
        if self.sent >= self.attempts:
            return False
        if self.last_s is None or now_s - self.last_s >= self.retry_s:
            self.sent += 1
            self.last_s = now_s
            return True
        return False

    def expired(self, now_s: float) -> bool:
        return (self.sent >= self.attempts and self.last_s is not None
                and now_s - self.last_s >= self.retry_s)  # fmt: skip

    def reset(self) -> None:
        self.sent, self.last_s = 0, None


@dataclass(frozen=True, slots=True)
class ParamSetResult:
    """``in_force`` is the value the payload answered with (None: no answer)."""

    system_id: int
    name: str
    requested: float
    in_force: float | None
    param_type: int


class ParamSet:
    """PARAM_SET ``name`` = ``value`` on the service and wait for its PARAM_VALUE.

    Without ``known`` (an earlier PARAM_VALUE of that name) the parameter is read first, for its
    type: PARAM_SET must carry the type the payload uses.
    """

    def __init__(self, codec: MavCodec, target_system: int, name: str, value: float,
                 known: ParamValue | None = None, target_component: int = control.COMPID_SERVICE,
                 retry_s: float = 1.0, attempts: int = 4) -> None:  # fmt: skip
        self._codec, self.target, self.comp = codec, target_system, target_component
        self.name, self.value = name, value
        self._known = known
        self._retry = _Retry(retry_s, attempts)
        self.result: ParamSetResult | None = None

    @property
    def done(self) -> bool:
        return self.result is not None

    def tick(self, now_s: float) -> list[Any]:
        if self.done:
            return []
        if self._retry.expired(now_s):
            ptype = self._known.param_type if self._known else dialect.MAV_PARAM_TYPE_REAL32
            self.result = ParamSetResult(self.target, self.name, self.value, None, ptype)
            return []
        if not self._retry.due(now_s):
            return []
        mav, pid = self._codec.mav, self.name.encode("ascii")
        if self._known is None:
            return [mav.param_request_read_encode(self.target, self.comp, pid, -1)]
        return [mav.param_set_encode(self.target, self.comp, pid, float(self.value),
                                     self._known.param_type)]  # fmt: skip

    def on_event(self, event: Event, now_s: float) -> None:
        if self.done or not isinstance(event, ParamValue):
            return
        if event.system_id != self.target or event.name != self.name:
            return
        if self._known is None:  # the read came back: now set, with its type
            self._known = event
            self._retry.reset()
            return
        self.result = ParamSetResult(self.target, self.name, self.value, event.value,
                                     event.param_type)  # fmt: skip


@dataclass(frozen=True, slots=True)
class ParamListResult:
    system_id: int
    params: tuple[ParamValue, ...]
    count: int | None

    @property
    def complete(self) -> bool:
        return self.count is not None and len(self.params) == self.count


class ParamList:
    """PARAM_REQUEST_LIST, then PARAM_REQUEST_READ by index for what is missing after a pause."""

    def __init__(self, codec: MavCodec, target_system: int,
                 target_component: int = control.COMPID_SERVICE, retry_s: float = 1.0,
                 attempts: int = 4) -> None:  # fmt: skip
        self._codec, self.target, self.comp = codec, target_system, target_component
        self._retry = _Retry(retry_s, attempts)
        self._count: int | None = None
        self._got: dict[int, ParamValue] = {}
        self.result: ParamListResult | None = None

    @property
    def done(self) -> bool:
        return self.result is not None

    def _finish(self) -> None:
        params = tuple(self._got[i] for i in sorted(self._got))
        self.result = ParamListResult(self.target, params, self._count)

    def tick(self, now_s: float) -> list[Any]:
        if self.done:
            return []
        if self._count is not None and len(self._got) >= self._count:
            self._finish()
            return []
        if self._retry.expired(now_s):
            self._finish()
            return []
        if not self._retry.due(now_s):
            return []
        mav = self._codec.mav
        if self._count is None:
            return [mav.param_request_list_encode(self.target, self.comp)]
        missing = [i for i in range(self._count) if i not in self._got][:_MAX_READS_PER_ROUND]
        return [mav.param_request_read_encode(self.target, self.comp, b"", i) for i in missing]

    def on_event(self, event: Event, now_s: float) -> None:
        if self.done or not isinstance(event, ParamValue) or event.system_id != self.target:
            return
        if event.count > 0 and 0 <= event.index < event.count:
            self._count = event.count
            self._got[event.index] = event
            # Values are still coming: wait a whole pause before asking for the missing ones.
            self._retry.reset()
            self._retry.sent, self._retry.last_s = 1, now_s


@dataclass(frozen=True, slots=True)
class DropResult:
    """``result`` is the MAV_RESULT of the board's COMMAND_ACK (None: no answer)."""

    system_id: int
    preset: str
    preset_index: int
    result: int | None

    @property
    def accepted(self) -> bool:
        return self.result == dialect.MAV_RESULT_ACCEPTED


class Drop:
    """MAV_CMD_SOILPROBE_DROP_PRESET to the probe board (through the service) until it ACKs.

    An IN_PROGRESS ack stops the retries; the final ack must then come within ``in_progress_s``.
    """

    def __init__(self, codec: MavCodec, target_system: int, preset: str,
                 v0_mps: float | None = None, gravity_mps2: float | None = None,
                 retry_s: float = 1.0, attempts: int = 4,
                 in_progress_s: float = 10.0) -> None:  # fmt: skip
        self._codec, self.target = codec, target_system
        self.preset, self.index = preset, preset_index(preset)
        self.v0_mps, self.gravity_mps2 = v0_mps, gravity_mps2
        self._retry = _Retry(retry_s, attempts)
        self._in_progress_s = in_progress_s
        self._in_progress_since: float | None = None
        self.result: DropResult | None = None

    @property
    def done(self) -> bool:
        return self.result is not None

    def tick(self, now_s: float) -> list[Any]:
        if self.done:
            return []
        since = self._in_progress_since
        if since is not None:
            if now_s - since >= self._in_progress_s:
                self.result = DropResult(self.target, self.preset, self.index,
                                         dialect.MAV_RESULT_IN_PROGRESS)  # fmt: skip
            return []
        if self._retry.expired(now_s):
            self.result = DropResult(self.target, self.preset, self.index, None)
            return []
        if not self._retry.due(now_s):
            return []
        cmd = control.DropPreset(self.index, self.v0_mps, self.gravity_mps2,
                                 confirmation=self._retry.sent - 1)  # fmt: skip
        return [control.drop_preset_msg(self._codec, self.target, control.COMPID_BOARD, cmd)]

    def on_event(self, event: Event, now_s: float) -> None:
        if self.done or not isinstance(event, AckReceived) or event.system_id != self.target:
            return
        if event.command != control.CMD_DROP_PRESET:
            return
        if event.target_system not in (0, self._codec.system_id):
            return
        if event.result == dialect.MAV_RESULT_IN_PROGRESS:
            if self._in_progress_since is None:
                self._in_progress_since = now_s
            return
        self.result = DropResult(self.target, self.preset, self.index, event.result)
