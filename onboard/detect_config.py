"""The impact detector's settings (onboard.detect), checked against onboard.bounds."""

from __future__ import annotations

from dataclasses import dataclass

from onboard.bounds import check
from onboard.units import G0_MPS2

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
    rest_hold_s: float = 0.3  # the rest kept past the window that closes an impact, while it lasts
    rest_tol_g: float = 0.25
    max_impact_s: float = 3.0
    slow_trigger_g: float = 1.0  # a whole level window this far above the level (0: off)

    def __post_init__(self) -> None:
        for name in ("gravity_mps2", "trigger_g", "free_fall_trigger_g", "pre_s", "rest_window_s",
                     "rest_hold_s", "rest_tol_g", "max_impact_s", "slow_trigger_g"):
            check(name, getattr(self, name))  # the physical bounds of onboard.bounds

    def trigger_mps2(self, level_mps2: float, noise_mps2: float = 0.0) -> float:
        """The rise above a quiet level (m/s^2) that arms an impact: the free-fall trigger while
        the level is near 0, else the ordinary one; never within 6 noise rms (m/s^2) of the level
        (a noisy sensor must not trigger on its own noise)."""
        free_fall = abs(level_mps2) < 0.3 * max(self.gravity_mps2, 0.1 * G0_MPS2)
        base = (self.free_fall_trigger_g if free_fall else self.trigger_g) * G0_MPS2
        return max(base, 6.0 * noise_mps2)
