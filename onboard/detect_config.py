"""The impact detector's settings (onboard.detect), checked against onboard.bounds."""

from __future__ import annotations

from dataclasses import dataclass

from onboard.bounds import check

#: The rest that closes an impact under water (s): it alone gives the bias (the descent before
#: contact need not read exactly +1 g), past its first 20 ms (the rebound's last swing).
WATER_REST_WINDOW_S = 0.2


@dataclass(frozen=True, slots=True)
class DetectorConfig:
    """Trigger and windows. Times in s, thresholds in g (9.80665 m/s^2), gravity in m/s^2."""

    gravity_mps2: float = 9.81
    trigger_g: float = 3.0  # above a hanging / resting / steady-descent level (about +g)
    free_fall_trigger_g: float = 0.5  # above a free-fall level (about 0): only contact makes force
    pre_s: float = 0.08
    rest_window_s: float = 0.03
    rest_tol_g: float = 0.25
    max_impact_s: float = 3.0
    slow_trigger_g: float = 1.0  # a whole level window this far above the level (0: off)

    def __post_init__(self) -> None:
        for name in ("gravity_mps2", "trigger_g", "free_fall_trigger_g", "pre_s", "rest_window_s",
                     "rest_tol_g", "max_impact_s", "slow_trigger_g"):
            check(name, getattr(self, name))  # the physical bounds of onboard.bounds
