"""The editor's step time: the current frame's and the worst of the last second."""
from __future__ import annotations

import time
from collections import deque

#: Seconds over which the worst step time is taken.
WINDOW_SECONDS = 1.0


class FrameTimes:
    """Step durations (milliseconds) of recent frames.

    Parameters
    ----------
    window : float
        Seconds of history that :meth:`worst` looks at.
    clock : callable
        Seconds, monotonic (``time.monotonic``; tests pass their own).
    """

    def __init__(self, window=WINDOW_SECONDS, clock=time.monotonic):
        self.window = float(window)
        self.clock = clock
        self._samples = deque()  # (time, ms)
        self.last = 0.0

    def record(self, ms):
        now = self.clock()
        self.last = float(ms)
        self._samples.append((now, self.last))
        self._drop(now)

    def _drop(self, now):
        while self._samples and now - self._samples[0][0] > self.window:
            self._samples.popleft()

    def worst(self):
        """Largest step time (ms) recorded within the window (0 when none)."""
        self._drop(self.clock())
        return max((ms for _, ms in self._samples), default=0.0)
