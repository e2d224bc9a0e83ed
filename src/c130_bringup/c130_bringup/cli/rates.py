"""The arithmetic of ``ros2 topic hz``, with no graph: arrival times in, the statistics
ros2topic prints out (the verb in ``topic.py`` is a thin loop around it)."""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

DEFAULT_WINDOW_SIZE = 10000
#: ros2topic reports once a second of arrivals.
REPORT_EVERY_NS = 1_000_000_000


@dataclass(frozen=True)
class HzStats:
    rate: float
    """Arrivals per second: 1 / the mean interval."""
    min_s: float
    max_s: float
    std_s: float
    """Standard deviation of the intervals (population)."""
    window: int
    """How many intervals the figures are over."""

    def text(self) -> str:
        return (f"average rate: {self.rate:.3f}\n\tmin: {self.min_s:.3f}s max: "
                f"{self.max_s:.3f}s std dev: {self.std_s:.5f}s window: {self.window}")


class TopicHz:
    """The intervals between the last ``window`` + 1 arrivals of one topic."""

    def __init__(self, window: int = DEFAULT_WINDOW_SIZE):
        self.intervals: deque[int] = deque(maxlen=window)
        self.last_ns: int | None = None
        self.reported_ns: int | None = None

    def add(self, now_ns: int) -> None:
        """One arrival at ``now_ns``. A clock that went back starts the count afresh."""
        if self.last_ns is not None and now_ns >= self.last_ns:
            self.intervals.append(now_ns - self.last_ns)
        else:
            self.intervals.clear()
            self.reported_ns = None
        self.last_ns = now_ns

    def stats(self) -> HzStats | None:
        """The figures over the window; None before the second arrival."""
        if not self.intervals:
            return None
        n = len(self.intervals)
        mean = sum(self.intervals) / n
        std = math.sqrt(sum((x - mean) ** 2 for x in self.intervals) / n)
        return HzStats(1e9 / mean if mean > 0 else 0.0, min(self.intervals) / 1e9,
                       max(self.intervals) / 1e9, std / 1e9, n)

    def report(self) -> HzStats | None:
        """The figures when a report is due, as ros2topic prints them: the first once a
        second of arrivals has passed since the second arrival, then one a second (of
        arrivals: a topic that stops gets no more reports)."""
        if not self.intervals:
            return None
        if self.reported_ns is None:
            self.reported_ns = self.last_ns
            return None
        if self.last_ns < self.reported_ns + REPORT_EVERY_NS:
            return None
        self.reported_ns = self.last_ns
        return self.stats()
