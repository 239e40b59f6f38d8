"""Impact detection on a continuous sample stream, a block at a time (pure: arrays in, Impacts out).

An impact is armed when the specific force rises ``trigger_g`` above the level of the quiet stream
before it (about 0 in free fall, about +g hanging, resting or in a steady descent), or when a whole
quiet-level window (~20 ms) stands ``slow_trigger_g`` above that level (a slow onset that never
jumps: a drop through water into soft mud, whose reading rises over tens of ms to a few g; a knock
is too short to hold it), and closed once the probe has rested (specific force within
``rest_tol_g`` of +g) for ``rest_window_s`` and that rest has been held for ``rest_hold_s`` more
(or until a knock ends it). The Impact holds ``pre_s`` of samples before the trigger and the rest
window and the held rest after the stop.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.detect_config import WATER_REST_WINDOW_S as WATER_REST_WINDOW_S
from onboard.detect_config import DetectorConfig as DetectorConfig
from onboard.detect_history import SampleHistory
from onboard.detect_levels import QuietLevel, window_stats
from onboard.detect_levels import count_missing as count_missing
from onboard.detect_levels import median as _median
from onboard.detect_rest import first_rest, rest_center_mps2, rest_tolerances, stuck_start
from onboard.impact import Flag, Impact
from onboard.units import G0_MPS2

FloatArray = NDArray[np.float64]


class ImpactDetector:
    """Feed blocks with :meth:`push`; complete impacts come back as they close.

    Holds a bounded history (``pre_s`` and three level windows, or at most ``max_impact_s`` plus
    the rest window and its hold, and the block being taken), so memory stays fixed whatever the
    stream does.
    """

    def __init__(self, config: DetectorConfig, first_impact_id: int = 1, bulk: bool = True) -> None:
        self.config = config
        # bulk: whole level windows of a quiet block are taken at once (the same figures);
        # False keeps to the window-by-window path, the reference the tests compare it with
        self.bulk = bulk
        self._next_id = first_impact_id
        self._history = SampleHistory()
        self._armed_at: float | None = None  # trigger time (s) of the impact being collected
        self._rest_since: float | None = None
        # samples still to hold after the rest window that closes the impact (None: not holding)
        self._hold_left: int | None = None
        # the held rest's last value and how many samples in a row have read it exactly
        self._same_value, self._same_run = math.nan, 0
        self._quiet = QuietLevel()  # the quiet stream's level and noise before the trigger
        self._run_a: list[FloatArray] = []  # samples of the current rest-candidate run, earlier blocks
        self._run_t: list[FloatArray] = []
        self._to_level = 0  # samples still to come before the level is next computed
        self._head_t: list[float] = []  # the stream's first sample times, until the rate is known
        self._last_t = -math.inf
        self._rate_hz = math.nan

    @property
    def collecting(self) -> bool:
        """True while an impact is open (armed, not yet closed)."""
        return self._armed_at is not None

    @property
    def holding(self) -> bool:
        """True while an impact at rest is held open (DetectorConfig.rest_hold_s): it is whole,
        and :meth:`flush` closes it as rested."""
        return self._hold_left is not None

    @property
    def held_samples(self) -> int:
        """Samples of stream history held now (the bound on the detector's memory)."""
        return len(self._history)

    def push(self, t_s: FloatArray, accel_mps2: FloatArray) -> list[Impact]:
        """Append samples (sensor time, s; specific force, m/s^2). Returns the impacts that closed."""
        t = np.asarray(t_s, dtype=np.float64)
        a = np.asarray(accel_mps2, dtype=np.float64)
        if t.size == 0:
            return []
        # the usual block (finite, time increasing from the last one) is taken as it is
        if not (t[0] > self._last_t and math.isfinite(t[-1]) and np.isfinite(a).all()
                and bool((t[1:] > t[:-1]).all())):
            keep = np.isfinite(t) & np.isfinite(a)
            t, a = t[keep], a[keep]
            if t.size == 0:
                return []
            # only samples later than every sample before them (time never goes backwards)
            prev_max = np.maximum.accumulate(np.concatenate([[self._last_t], t[:-1]]))
            later = t > prev_max
            t, a = t[later], a[later]
            if t.size == 0:
                return []
        if not math.isfinite(self._rate_hz):
            # from the stream's first 16 samples, however they arrive
            n_before = len(self._head_t)
            self._head_t.extend(t[:16 - n_before].tolist())
            if len(self._head_t) >= 16:
                self._rate_hz = 1.0 / float(np.median(np.diff(self._head_t)))
                # the level windows count from the stream's first sample, whichever block the
                # rate became known in: their phase must not depend on how the stream was cut
                self._to_level = max(self._level_window() - n_before, 1)
        self._last_t = float(t[-1])
        out: list[Impact] = []
        start = 0
        while start < t.size:
            start = self._scan(t, a, start, out)
        return out

    def flush(self) -> Impact | None:
        """Close the open impact, if any, as ``no_rest`` (the stream ended while it was moving)."""
        if self._armed_at is None:
            return None
        return self._close(no_rest=self._hold_left is None)

    # -- internals -------------------------------------------------------------------------------

    def _scan(self, t: FloatArray, a: FloatArray, start: int, out: list[Impact]) -> int:
        """Process t[start:], appending at most one closed impact; return where to resume."""
        cfg = self.config
        g = cfg.gravity_mps2
        if self._armed_at is None:
            if self.bulk and math.isfinite(self._quiet.level):  # a level, so a rate, is known
                start = self._quiet_windows(t, a, start)
                if start == t.size:
                    return start
            return self._scan_quiet(t, a, start)
        # collecting: look for a run of rest samples lasting rest_window_s
        seg_t, seg_a = t[start:], a[start:]
        tol_sample, tol_mean, tol_trend = self._rest_tolerances()
        center = rest_center_mps2(g, self._quiet.level)
        if self._hold_left is not None:
            # the rest is held while it lasts, up to rest_hold_s, so the analysis sees more of it
            # (a last slow creep at low gravity can pass the window for rest): until a knock or a
            # lift, at twice the rest's sample tolerance (which noise does not reach over a hold
            # many windows long; left out), or for rest_hold_s of samples (counted, not timed: the
            # stream's time stamps must not move its last sample)
            moved = np.flatnonzero(np.abs(seg_a - center) > 2.0 * tol_sample)
            last = min(int(moved[0]) if moved.size else seg_t.size + 1, self._hold_left)
            stuck = self._stuck_from(seg_a[:min(last, seg_t.size)])
            if stuck is not None:  # a reading that stopped varying is no rest: left out
                if stuck < 0:
                    self._history.drop_last(-stuck)
                last = max(stuck, 0)
            if last <= seg_t.size:
                self._history.append(seg_t[:last], seg_a[:last])
                out.append(self._close(no_rest=False))
                return start + last
            self._history.append(seg_t, seg_a)
            self._hold_left -= seg_t.size
            return t.size
        quiet = np.abs(seg_a - center) <= tol_sample
        n_win = self._rest_window_samples()
        idx = 0
        while idx < seg_t.size:
            if self._rest_since is None:
                nxt = np.flatnonzero(quiet[idx:])
                if nxt.size == 0:
                    break
                idx += int(nxt[0])
                self._rest_since = float(seg_t[idx])
                self._run_a, self._run_t = [], []
            brk = np.flatnonzero(~quiet[idx:])
            run_end = idx + int(brk[0]) if brk.size else seg_t.size
            found = first_rest(self._run_t, self._run_a, seg_t[idx:run_end], seg_a[idx:run_end],
                               n_win, center, tol_mean, tol_trend)
            if found is not None:
                end, self._rest_since = found[0] + idx, found[1]
                self._history.append(seg_t[:end], seg_a[:end])
                if cfg.rest_hold_s > 0.0:
                    self._hold_left = max(int(round(cfg.rest_hold_s * self._rate_hz)), 1) \
                        if math.isfinite(self._rate_hz) else 1
                    self._same_value, self._same_run = math.nan, 0
                    return start + end
                out.append(self._close(no_rest=False))
                return start + end
            if brk.size:
                self._rest_since = None
                self._run_a, self._run_t = [], []
                idx = run_end
            else:
                self._run_a.append(seg_a[idx:run_end].copy())
                self._run_t.append(seg_t[idx:run_end].copy())
                break
        assert self._armed_at is not None
        late = np.flatnonzero(seg_t > self._armed_at + cfg.max_impact_s)
        if late.size:  # at the first sample past the limit, whatever the block size
            end = int(late[0]) + 1
            self._history.append(seg_t[:end], seg_a[:end])
            out.append(self._close(no_rest=True))
            return start + end
        self._history.append(seg_t, seg_a)
        return t.size

    def _scan_quiet(self, t: FloatArray, a: FloatArray, start: int) -> int:
        """:meth:`_scan` while no impact is armed, up to the next level window's end."""
        cfg = self.config
        # The level is computed at fixed sample counts of the stream (every half window), and
        # a trigger is searched against the level in force at each sample: how the stream was
        # cut into blocks cannot change what is detected.
        if not math.isfinite(self._rate_hz):
            self._history.append(t[start:], a[start:])
            return t.size
        stop = t.size if self._to_level <= 0 else min(t.size, start + self._to_level)
        if math.isfinite(self._quiet.level):
            above = np.flatnonzero(a[start:stop] > self._quiet.level + self._trigger_mps2())
            if above.size:
                i = start + int(above[0])
                self._history.append(t[start:i], a[start:i])
                self._history.trim(float(t[i]) - cfg.pre_s)
                self._armed_at = float(t[i])
                self._rest_since = None
                self._to_level -= i - start
                return i
        self._history.append(t[start:stop], a[start:stop])
        self._to_level -= stop - start
        if self._to_level <= 0:
            window = self._level_sample()
            if self._slow_onset(window):
                self._to_level = self._level_window()
                return stop
            self._update_level(window)
            self._to_level = self._level_window()
            self._trim_quiet()
        return stop

    def _quiet_windows(self, t: FloatArray, a: FloatArray, start: int) -> int:
        """What :meth:`_scan_quiet` does window by window, for the level windows that end in
        t[start:] (the first one begun in the history), with their figures taken at once; up to
        the first window where something happens (a trigger, a slow onset), left to
        :meth:`_scan_quiet`. Returns where to resume."""
        cfg = self.config
        w = self._level_window()
        head = w - self._to_level  # the current window's samples in the history
        n = (t.size - start + head) // w
        if n < BULK_MIN_WINDOWS:
            return start
        x = a[start:start + n * w - head]
        if head:  # tested against this same level already: no trigger among them
            x = np.concatenate([self._history.last_values(head), x])
        q = self._quiet
        peaks, levels, noises = window_stats(x, w, q.step or 0.0)
        slow = cfg.slow_trigger_g * G0_MPS2 if cfg.slow_trigger_g > 0 else math.inf
        done = 0
        for peak, new, noise in zip(peaks, levels, noises, strict=True):
            # the same float expressions as _scan_quiet, _slow_onset and _update_level
            trigger = self._trigger_mps2()
            rise = max(slow, 6.0 * q.noise)
            if peak > q.level + trigger or new > q.base() + rise:
                break  # a trigger or a slow onset: _scan_quiet arms it
            if q.follows(new, trigger):
                q.take(new, noise)
            done += 1
        if done == 0:
            return start
        end = start + done * w - head
        # of these samples only the tail _trim_quiet keeps is history
        first = start
        if end - start >= 3 * w:
            cut = min(float(t[end - 3 * w]) - cfg.pre_s, float(t[end - 1]) - max(cfg.pre_s, 0.025))
            first += int(np.searchsorted(t[start:end], cut))
        self._history.append(t[first:end], a[first:end])
        self._trim_quiet()
        self._to_level = w
        return end

    def _slow_onset(self, window: tuple[FloatArray, float] | None) -> bool:
        """Arm on a slow onset: the last level window's median (``window``: its samples and their
        median) ``slow_trigger_g`` (and 6 noise rms) above the lowest recent level. The impact is
        armed where the samples last rose through half that; True if armed."""
        cfg = self.config
        if cfg.slow_trigger_g <= 0 or not math.isfinite(self._quiet.level) or window is None:
            return False
        want = self._level_window()
        rise = max(cfg.slow_trigger_g * G0_MPS2, 6.0 * self._quiet.noise)
        base = self._quiet.base()
        if window[0].size < want or window[1] <= base + rise:
            return False
        # armed where the rise, walked back from now over three windows, crossed half of it (not
        # where this window began: the windows' phase must not move the impact)
        tt, ta = self._history.tail(3 * want)
        below = np.flatnonzero(ta <= base + 0.5 * rise)
        self._armed_at = float(tt[int(below[-1]) + 1]) if below.size and below[-1] + 1 < tt.size \
            else float(tt[0])
        self._rest_since = None
        self._history.trim(self._armed_at - cfg.pre_s)
        return True

    def _rest_tolerances(self) -> tuple[float, float, float]:
        return rest_tolerances(self.config, self._quiet.noise, self._rest_window_samples())

    def _rest_window_samples(self) -> int:
        """Samples in a rest window (``rest_window_s`` at the stream's rate)."""
        if not math.isfinite(self._rate_hz):
            return 64
        return max(int(round(self.config.rest_window_s * self._rate_hz)), 2)

    def _trigger_mps2(self) -> float:
        return self.config.trigger_mps2(self._quiet.level, self._quiet.noise)

    def _stuck_from(self, x: FloatArray) -> int | None:
        """Where, in the held rest's next samples ``x``, a reading that has stopped varying began
        (STUCK_SAMPLES equal values in a row on a sensor whose quiet stream showed noise of a step
        or more: a stuck sensor, or a replay's padding of exact +g), as an index into ``x``
        (negative: that many samples back, already in the record); None if none. Keeps the run
        going into the next block."""
        # on a stream whose noise lies under the ADC's step a rest sits on one code for long runs
        noise = self._quiet.noise
        if x.size == 0 or not noise > 0 or noise < (self._quiet.step or 0.0):
            return None
        began, self._same_value, self._same_run = stuck_start(x, self._same_value, self._same_run)
        return began

    def _level_window(self) -> int:
        """Samples in the quiet-level window (~20 ms)."""
        return max(16, int(0.02 * self._rate_hz))

    def _level_sample(self) -> tuple[FloatArray, float] | None:
        """The last ~20 ms of the stream and their median (None before any sample)."""
        if not self._history:
            return None
        x = self._history.last_values(self._level_window())
        return x, _median(x)

    def _update_level(self, window: tuple[FloatArray, float] | None = None) -> None:
        """Track the quiet level (QuietLevel: the median of the last ~20 ms, robust to spikes, and
        its noise; ``window``: those samples and their median, if already taken)."""
        if window is None:
            window = self._level_sample()
        if window is None:
            return
        x, new = window
        if self._quiet.follows(new, self._trigger_mps2()):
            self._quiet.take_window(x, new)

    def _trim_quiet(self) -> None:
        """Drop the history that no later trigger, slow onset or level can need: what is older than
        pre_s before the last three level windows (a slow onset arms no earlier) and older than
        the last max(pre_s, 25 ms). Whole blocks are kept: however the stream was cut, what any
        of them needs remains."""
        t_from = self._history.time_of_last(3 * self._level_window())
        if t_from is not None:
            pre = self.config.pre_s
            self._history.trim(min(t_from - pre, self._history.last_time() - max(pre, 0.025)))

    def _close(self, no_rest: bool) -> Impact:
        t, a = self._history.joined()
        assert self._armed_at is not None
        # exactly pre_s before the trigger: the history kept is whole blocks, and how the stream
        # was cut into blocks must not change what the analysis sees
        first = int(np.searchsorted(t, self._armed_at - self.config.pre_s))
        t, a = t[first:], a[first:]
        i_trig = int(np.searchsorted(t, self._armed_at))
        rest_from = self._rest_since if (self._rest_since is not None and not no_rest) else t[-1]
        i_stop = min(int(np.searchsorted(t, rest_from)), t.size - 1)
        flags: set[Flag] = set()
        missing = count_missing(t)
        if missing:
            flags.add(Flag.SAMPLES_MISSING)
        if no_rest:
            flags.add(Flag.NO_REST)
        rate = self._rate_hz if math.isfinite(self._rate_hz) else 1.0 / float(np.median(np.diff(t)))
        imp = Impact(self._next_id, t, a, rate, i_trig, i_stop, frozenset(flags), missing)
        self._next_id += 1
        self._armed_at = None
        self._rest_since = None
        self._hold_left = None
        self._run_a, self._run_t = [], []
        # the rest segment is the new quiet level; keep it as pre-trigger history of the next impact
        keep = t >= t[-1] - self.config.pre_s
        self._history.replace(t[keep], a[keep])
        self._quiet.restart()  # the rest is the new quiet level
        self._update_level()
        self._to_level = self._level_window()
        return imp


#: Whole level windows a quiet block must hold to take their figures at once (fewer: one by one).
BULK_MIN_WINDOWS = 1


def detect_impacts(t_s: FloatArray, accel_mps2: FloatArray, config: DetectorConfig,
                   block: int = 4096) -> list[Impact]:
    """All impacts of a whole trace, fed block by block exactly as the live stream would be.

    An impact still open at the end of the trace is closed with the ``no_rest`` flag.
    """
    det = ImpactDetector(config)
    out: list[Impact] = []
    for i in range(0, t_s.size, block):
        out.extend(det.push(t_s[i:i + block], accel_mps2[i:i + block]))
    last = det.flush()
    if last is not None:
        out.append(last)
    return out
