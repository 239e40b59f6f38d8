"""Heartbeat, the drop-into-preset command and its COMMAND_ACK (pure message builders/readers).

Component ids: the onboard service is MAV_COMP_ID_ONBOARD_COMPUTER (191), the probe board
MAV_COMP_ID_PERIPHERAL (158). See docs/wire.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect

COMPID_SERVICE = dialect.MAV_COMP_ID_ONBOARD_COMPUTER
COMPID_BOARD = dialect.MAV_COMP_ID_PERIPHERAL
CMD_DROP_PRESET = dialect.MAV_CMD_SOILPROBE_DROP_PRESET


def heartbeat_msg(codec: MavCodec, mav_type: int = dialect.MAV_TYPE_ONBOARD_CONTROLLER,
                  state: int = dialect.MAV_STATE_ACTIVE) -> Any:  # fmt: skip
    """HEARTBEAT of a non-autopilot component (MAV_AUTOPILOT_INVALID), about 1 Hz."""
    return codec.mav.heartbeat_encode(mav_type, dialect.MAV_AUTOPILOT_INVALID, 0, 0, state)


@dataclass(frozen=True, slots=True)
class DropPreset:
    """MAV_CMD_SOILPROBE_DROP_PRESET: drop into soil preset ``preset_index``; ``v0_mps`` and
    ``gravity_mps2`` override the preset's own values when not None."""

    preset_index: int
    v0_mps: float | None = None
    gravity_mps2: float | None = None
    confirmation: int = 0


def _override(x: float) -> float | None:
    return None if (math.isnan(x) or x == 0.0) else float(x)


def drop_preset_msg(codec: MavCodec, target_system: int, target_component: int,
                    cmd: DropPreset) -> Any:  # fmt: skip
    """COMMAND_LONG carrying ``cmd`` (param1 preset, param2 velocity, param3 gravity; 0 = default)."""
    return codec.mav.command_long_encode(
        target_system, target_component, CMD_DROP_PRESET, cmd.confirmation,
        float(cmd.preset_index), cmd.v0_mps or 0.0, cmd.gravity_mps2 or 0.0, 0.0, 0.0, 0.0, 0.0,
    )  # fmt: skip


def read_drop_preset(msg: Any) -> DropPreset | None:
    """The DropPreset in a COMMAND_LONG, or None if it is another command or param1 is not a
    non-negative whole number."""
    if msg.get_type() != "COMMAND_LONG" or int(msg.command) != CMD_DROP_PRESET:
        return None
    p1 = float(msg.param1)
    if not (math.isfinite(p1) and p1 >= 0 and p1 == int(p1)):
        return None
    return DropPreset(int(p1), _override(float(msg.param2)), _override(float(msg.param3)),
                      int(msg.confirmation))  # fmt: skip


def is_for_me(msg: Any, system_id: int, component_id: int) -> bool:
    """True if a targeted message (COMMAND_LONG, PARAM_*...) is addressed to us or broadcast (0)."""
    ts = int(getattr(msg, "target_system", 0))
    tc = int(getattr(msg, "target_component", 0))
    return ts in (0, system_id) and tc in (0, component_id)


def command_ack_msg(codec: MavCodec, command_msg: Any, result: int, progress: int = 0) -> Any:
    """COMMAND_ACK answering ``command_msg`` (a COMMAND_LONG) with a MAV_RESULT, addressed back."""
    return codec.mav.command_ack_encode(
        int(command_msg.command), result, progress, 0,
        command_msg.get_srcSystem(), command_msg.get_srcComponent(),
    )  # fmt: skip
