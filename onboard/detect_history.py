"""The impact detector's sample history (onboard.detect): the stream's recent blocks, kept whole.

The detector keeps what a later trigger, level or record can need and nothing more; this holds it
as the blocks they came in (no copy of the whole on every push) and answers for its tail and its
span. Whole blocks are dropped from the front, so however the stream was cut, every sample a
record needs is still there; the record itself is cut exactly from the joined blocks.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class SampleHistory:
    """Blocks of (sensor time s, specific force m/s^2), oldest first."""

    def __init__(self) -> None:
        self._blocks: deque[tuple[FloatArray, FloatArray]] = deque()

    def __bool__(self) -> bool:
        return bool(self._blocks)

    def __len__(self) -> int:
        """Samples held."""
        return sum(bt.size for bt, _ba in self._blocks)

    def append(self, t: FloatArray, a: FloatArray) -> None:
        """Keep a copy of these samples (none: nothing)."""
        if t.size:
            self._blocks.append((t.copy(), a.copy()))

    def replace(self, t: FloatArray, a: FloatArray) -> None:
        """Forget everything and hold these samples alone."""
        self._blocks.clear()
        self.append(t, a)

    def last_time(self) -> float:
        """The newest sample's time (s); the history must not be empty."""
        return float(self._blocks[-1][0][-1])

    def _newest(self, want: int) -> tuple[list[tuple[FloatArray, FloatArray]], int]:
        """The fewest newest blocks that hold ``want`` samples (all, if fewer are held), oldest
        first, and how many samples they hold."""
        out: list[tuple[FloatArray, FloatArray]] = []
        have = 0
        for block in reversed(self._blocks):
            out.append(block)
            have += block[0].size
            if have >= want:
                break
        out.reverse()
        return out, have

    def tail(self, want: int) -> tuple[FloatArray, FloatArray]:
        """The last ``want`` samples (times, values); fewer if it holds fewer."""
        blocks, _ = self._newest(want)
        return (np.concatenate([bt for bt, _ba in blocks])[-want:],
                np.concatenate([ba for _bt, ba in blocks])[-want:])

    def last_values(self, want: int) -> FloatArray:
        """The last ``want`` values (fewer if it holds fewer), without their times."""
        blocks, _ = self._newest(want)
        return np.concatenate([ba for _bt, ba in blocks])[-want:]

    def time_of_last(self, want: int) -> float | None:
        """The time of the ``want``-th sample from the end (s), or None if fewer are held."""
        blocks, have = self._newest(want)
        return float(blocks[0][0][have - want]) if have >= want else None

    def drop_last(self, n: int) -> None:
        """Take the newest ``n`` samples off."""
        while n > 0 and self._blocks:
            bt, ba = self._blocks.pop()
            if bt.size > n:
                self._blocks.append((bt[:-n], ba[:-n]))
                return
            n -= bt.size

    def trim(self, t_keep_from: float) -> None:
        """Drop the whole blocks that end before ``t_keep_from`` (s)."""
        while self._blocks and self._blocks[0][0][-1] < t_keep_from:
            self._blocks.popleft()

    def joined(self) -> tuple[FloatArray, FloatArray]:
        """Every sample held, as one (times, values) pair."""
        return (np.concatenate([b[0] for b in self._blocks]),
                np.concatenate([b[1] for b in self._blocks]))
